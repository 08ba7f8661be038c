// Tokenize files with a TextMate grammar the way VS Code does (vscode-textmate + vscode-oniguruma).
//
// usage: node tokenize.mjs GRAMMAR.tmLanguage.json FILE...
// prints {"FILE": [[[start, end, [scope, ...]], ...] per line], ...} as JSON on stdout.

import { readFileSync } from "node:fs";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const [grammarPath, ...files] = process.argv.slice(2);
const wasm = readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm")).buffer;
const onigLib = oniguruma.loadWASM(wasm).then(() => ({
  createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
  createOnigString: (text) => new oniguruma.OnigString(text),
}));
const raw = vsctm.parseRawGrammar(readFileSync(grammarPath, "utf8"), grammarPath);
const registry = new vsctm.Registry({
  onigLib,
  loadGrammar: async (scopeName) => (scopeName === raw.scopeName ? raw : null),
});

const grammar = await registry.loadGrammar(raw.scopeName);
const result = {};
for (const file of files) {
  let stack = vsctm.INITIAL;
  result[file] = readFileSync(file, "utf8")
    .split(/\r?\n/)
    .map((line) => {
      const { tokens, ruleStack, stoppedEarly } = grammar.tokenizeLine(line, stack);
      if (stoppedEarly) throw new Error(`${file}: tokenizing stopped early on: ${line}`);
      stack = ruleStack;
      return tokens.map((t) => [t.startIndex, Math.min(t.endIndex, line.length), t.scopes]);
    });
}
process.stdout.write(JSON.stringify(result));
