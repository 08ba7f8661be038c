"""`tnetc lsp`: a language server for `.tnet` files (needs the `lsp` extra: pygls)."""
