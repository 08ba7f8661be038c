"""The foundation every part of tnetc may use, and which uses no other part: bounded reads and safe
writes (`fileio`, `jsonfile`, `output`), the project root (`project`), the user's signed cache
(`usercache`), the run journal (`journal`), the data folders (`resources`), limits, line ends,
spans, JSON text, suggestions and the collector pause."""
