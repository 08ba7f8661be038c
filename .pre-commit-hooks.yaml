# pre-commit hooks of tnetc (https://pre-commit.com): lint and format-check .tnet knowledge bases.
- id: tnetc-lint
  name: tnetc lint
  description: Lint .tnet knowledge bases with the check and style rules of tnetc.
  entry: tnetc lint
  language: python
  files: \.tnet$
- id: tnetc-fmt
  name: tnetc fmt
  description: Check that .tnet knowledge bases are in tnetc's canonical layout.
  entry: tnetc fmt --check
  language: python
  files: \.tnet$
