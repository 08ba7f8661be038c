// The tnet extension: the language server `tnetc lsp` over stdio, restarted when `tnetc.path` changes.
"use strict";

const path = require("path");
const { workspace } = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

// A relative path with a directory part (`.venv/bin/tnetc`) is taken from the first workspace folder.
function serverCommand() {
  const setting = workspace.getConfiguration("tnetc").get("path") || "tnetc";
  const folder = workspace.workspaceFolders?.[0]?.uri.fsPath;
  const relative = !path.isAbsolute(setting) && /[\\/]/.test(setting);
  return { command: folder && relative ? path.join(folder, setting) : setting, cwd: folder };
}

function startClient() {
  const { command, cwd } = serverCommand();
  const serverOptions = { command, args: ["lsp"], transport: TransportKind.stdio, options: { cwd } };
  const clientOptions = { documentSelector: [{ scheme: "file", language: "tnet" }] };
  client = new LanguageClient("tnetc", "tnetc language server", serverOptions, clientOptions);
  return client.start();
}

async function stopClient() {
  if (client) {
    const running = client;
    client = undefined;
    await running.stop();
  }
}

function activate(context) {
  context.subscriptions.push(
    workspace.onDidChangeConfiguration(async (event) => {
      if (event.affectsConfiguration("tnetc.path")) {
        await stopClient();
        await startClient();
      }
    }),
  );
  return startClient();
}

function deactivate() {
  return stopClient();
}

module.exports = { activate, deactivate };
