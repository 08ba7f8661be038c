"""`tnetc test`: run the `test` blocks of knowledge bases, with JUnit XML for CI."""
