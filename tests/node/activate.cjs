// Run the VS Code extension's activate/deactivate against fakes of `vscode` and
// `vscode-languageclient/node`, and print what it asked of them as JSON.
//
// usage: node activate.cjs EXTENSION_DIR INITIAL_PATH CHANGED_PATH

"use strict";

const Module = require("node:module");
const path = require("node:path");

const [extensionDir, initialPath, changedPath] = process.argv.slice(2);
const log = [];
let setting = initialPath;
let onChange;

const vscode = {
  workspace: {
    workspaceFolders: [{ uri: { fsPath: "/workspace" } }],
    getConfiguration: (section) => ({ get: (key) => (section === "tnetc" && key === "path" ? setting : undefined) }),
    onDidChangeConfiguration: (listener) => {
      onChange = listener;
      return { dispose() {} };
    },
  },
};

class LanguageClient {
  constructor(id, name, serverOptions, clientOptions) {
    this.id = id;
    log.push({ event: "new", id, name, serverOptions, clientOptions });
  }
  async start() {
    log.push({ event: "start" });
  }
  async stop() {
    log.push({ event: "stop" });
  }
}
const languageclient = { LanguageClient, TransportKind: { stdio: 0, ipc: 1, pipe: 2, socket: 3 } };

const load = Module._load;
Module._load = function (request, ...rest) {
  if (request === "vscode") return vscode;
  if (request === "vscode-languageclient/node") return languageclient;
  return load.call(this, request, ...rest);
};

(async () => {
  const extension = require(path.resolve(extensionDir, require(path.resolve(extensionDir, "package.json")).main));
  const context = { subscriptions: [] };
  await extension.activate(context);
  setting = changedPath;
  await onChange({ affectsConfiguration: (name) => name === "tnetc.other" });
  log.push({ event: "unrelated change done" });
  await onChange({ affectsConfiguration: (name) => name === "tnetc.path" });
  await extension.deactivate();
  log.push({ event: "subscriptions", count: context.subscriptions.length });
  process.stdout.write(JSON.stringify(log));
})();
