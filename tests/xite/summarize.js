#!/usr/bin/env node
"use strict";
/*
 * What X_ITE reads from VRML97 / X3D files, summarised for tests/xite_oracle.py.
 *
 *   node summarize.js [--timeout S] FILE...      one JSON line per file on stdout
 *   node summarize.js [--timeout S] --jobs       the same for jobs read from stdin, one JSON
 *                                                object a line: {"path": FILE, "x3d": OUT}
 *                                                ("x3d", optional: also write X_ITE's X3D XML
 *                                                of the file there, as x3d-tidy would)
 *
 * One node process reads every file: starting node and X_ITE takes about 1.5 s. Each file is
 * parsed by X_ITE's own choice of parser (GoldenGate: VRML97 and X3D classic, X3D XML, X3D
 * JSON, glTF, OBJ, STL, PLY, SVG) into a scene that is never made live: no Script runs and
 * nothing is fetched (Inline, EXTERNPROTO, textures: browser option LoadUrlObjects is false),
 * so exactly one file is read, as vrmltools.load reads it. `--timeout` (60 s) bounds each file.
 *
 * Output lines are JSON objects with "xite": 1: first {"ready": true, "version": ...}, then one
 * per file, then {"done": true}. What X_ITE prints while reading a file (console.log, warn,
 * error, ...) is captured into that file's "messages". The counts follow the rules of
 * tests/oracle.py's Summary: a node counts once per place it is written (a USE counts under its
 * node's type and is not descended into); a PROTO instance counts under its PROTO's name, with
 * the nodes of the fields the file sets; nodes in PROTO bodies, interface defaults and Script
 * fields count; ROUTEs in PROTO bodies count.
 *
 * Two things in X_ITE are adjusted (see tests/ORACLE_NOTES.md, "X_ITE as an oracle"):
 * - PROTO instances are not expanded (X3DPrototypeInstance.realize does nothing, as X_ITE does
 *   itself for an EXTERNPROTO not loaded): the summary never looks into an instance's copy of
 *   its PROTO body, and building those copies is most of X_ITE's time on PROTO-heavy worlds
 *   (CIS2 TrainingStructure.wrl: 35 s, 15-21 s without); the summaries of the whole corpus are the
 *   same either way. XITE_EXPAND_PROTOS=1 expands them;
 * - names: X_ITE renames a node, PROTO or EXTERNPROTO when a later one reuses its name
 *   (`X` -> `X_1`), and, expanding instances, names the PROTO interface defaults it copies into
 *   them (`_1`, `_2` ...); the summary gives the names as the file wrote them and lists X_ITE's
 *   own in "renamed" ({X_ITE's name: the name written, or null}).
 */

require("./polyfill");

const fs = require("fs");
const path = require("path");
const url = require("url");
const zlib = require("zlib");

const messages = [];

function show(value) {
  if (value instanceof Error) return value.message;
  if (typeof value === "string") return value;
  try {
    return String(value);
  } catch {
    return Object.prototype.toString.call(value);
  }
}

for (const level of ["log", "info", "warn", "error", "debug", "trace"]) {
  console[level] = (...args) => messages.push({ level, text: args.map(show).join(" ") });
}

function emit(object) {
  fs.writeSync(1, `${JSON.stringify({ xite: 1, ...object })}\n`);
}

const X3D = require("x_ite-node");
const C = X3D.X3DConstants;

if (!process.env.XITE_EXPAND_PROTOS) {
  X3D.X3DPrototypeInstance.prototype.realize = function realize() {}; // no body: not expanded
}

// The first name each node, PROTO and EXTERNPROTO was given by the file. X_ITE's own names come
// from getUnique*Name, whose result is passed at once to add*/update* (see the header).
const written = new WeakMap();
{
  const context = X3D.X3DExecutionContext.prototype;
  let made = null;
  for (const unique of ["getUniqueName", "getUniqueProtoName", "getUniqueExternProtoName"]) {
    const original = context[unique];
    context[unique] = function (...args) {
      made = original.apply(this, args);
      return made;
    };
  }
  for (const kind of ["NamedNode", "ProtoDeclaration", "ExternProtoDeclaration"]) {
    for (const verb of ["add", "update"]) {
      const original = context[verb + kind];
      context[verb + kind] = function (name, object) {
        const ours = made === null || String(name) !== made;
        made = null;
        const target = object?.getValue?.() ?? object;
        if (ours && target && !written.has(target)) written.set(target, String(name));
        return original.call(this, name, object);
      };
    }
  }
}

class Counter {
  constructor() {
    this.nodes = new Map();
    this.defs = new Set();
    this.defCount = 0;
    this.useCount = 0;
    this.routes = 0;
    this.protos = new Set();
    this.externprotos = new Set();
    this.externprotoUrls = {};
    this.renamed = {};
    this.seen = new Set();
  }

  declaration(declaration) {
    const name = written.get(declaration) ?? null;
    if (declaration.getName() !== name) this.renamed[declaration.getName()] = name;
    return name ?? declaration.getName();
  }

  context(context) {
    for (const externproto of context.getExternProtoDeclarations()) {
      const name = this.declaration(externproto);
      this.externprotos.add(name);
      this.externprotoUrls[name] = Array.from(externproto._url, String);
    }
    for (const proto of context.getProtoDeclarations()) {
      this.protos.add(this.declaration(proto));
      for (const field of proto.getUserDefinedFields()) this.value(field);
      this.context(proto.getBody());
    }
    this.routes += context.getRoutes().length;
    for (const root of context.getRootNodes()) this.node(root?.getValue() ?? null);
  }

  value(field) {
    if (field.getReferences().size) return; // IS: the value is the interface's, written there
    if (field.getType() === C.SFNode) this.node(field.getValue());
    else if (field.getType() === C.MFNode) for (const item of field) this.node(item?.getValue());
  }

  node(node) {
    if (!node) return;
    const instance = node.getType().includes(C.X3DPrototypeInstance);
    const type = instance ? this.declaration(node.getProtoNode()) : node.getTypeName();
    this.nodes.set(type, (this.nodes.get(type) ?? 0) + 1);
    if (this.seen.has(node)) {
      this.useCount += 1;
      return;
    }
    this.seen.add(node);
    const name = written.get(node);
    if (name) {
      this.defCount += 1;
      this.defs.add(name);
    }
    if (node.getName() && node.getName() !== name) this.renamed[node.getName()] = name ?? null;
    for (const field of node.getPredefinedFields()) {
      // an instance's fields share its PROTO's default values unless the file set them
      if (!instance || !node.isDefaultValue(field)) this.value(field);
    }
    for (const field of node.getUserDefinedFields()) this.value(field); // Script, shaders
  }

  summary() {
    const sorted = (set) => [...set].sort();
    return {
      node_counts: Object.fromEntries([...this.nodes].sort()),
      def_names: sorted(this.defs),
      def_count: this.defCount,
      use_count: this.useCount,
      route_count: this.routes,
      proto_names: sorted(this.protos),
      externproto_names: sorted(this.externprotos),
      externproto_urls: this.externprotoUrls,
      renamed: this.renamed,
    };
  }
}

function withTimeout(promise, seconds) {
  let timer;
  const timeout = new Promise((_, reject) => {
    timer = setTimeout(() => reject(new Error(`X_ITE timed out after ${seconds} s`)), seconds * 1e3);
  });
  return Promise.race([promise, timeout]).finally(() => clearTimeout(timer));
}

async function read(browser, file) {
  let data = fs.readFileSync(file);
  if (data[0] === 0x1f && data[1] === 0x8b) data = zlib.gunzipSync(data); // as X_ITE's FileLoader
  const buffer = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
  const scene = new X3D.X3DScene(browser);
  scene.setWorldURL(url.pathToFileURL(path.resolve(file)).href);
  scene.setup();
  await new Promise((resolve, reject) => {
    try {
      new X3D.GoldenGate(scene).parseIntoScene(buffer, resolve, reject);
    } catch (error) {
      reject(error);
    }
  });
  return scene;
}

async function job(browser, { path: file, x3d }, timeout) {
  messages.length = 0;
  const start = performance.now();
  const out = { path: file };
  let scene = null;
  try {
    scene = await withTimeout(read(browser, file), timeout);
    out.ok = true;
    out.encoding = scene.getEncoding();
    out.version = scene.getSpecificationVersion();
    const counter = new Counter();
    counter.context(scene);
    Object.assign(out, counter.summary());
    if (x3d) fs.writeFileSync(x3d, scene.toXMLString({ style: "TIDY" }));
  } catch (error) {
    out.ok = false;
    out.error = show(error).trim();
  }
  out.seconds = (performance.now() - start) / 1e3;
  try {
    scene?.dispose();
  } catch {
    // a scene read half-way may not dispose cleanly; it is dropped all the same
  }
  out.messages = messages.splice(0);
  emit(out);
}

function parseArguments(argv) {
  const list = [];
  let timeout = 60;
  let stdin = false;
  for (let i = 0; i < argv.length; ++i) {
    if (argv[i] === "--timeout") timeout = Number(argv[++i]);
    else if (argv[i] === "--jobs") stdin = true;
    else list.push({ path: argv[i] });
  }
  if (stdin) {
    for (const line of fs.readFileSync(0, "utf8").split("\n")) {
      if (line.trim()) list.push(JSON.parse(line));
    }
  }
  return { list, timeout };
}

async function main() {
  const { list, timeout } = parseArguments(process.argv.slice(2));
  const start = performance.now();
  const browser = X3D.createBrowser().browser;
  browser.setBrowserOption("LoadUrlObjects", false);
  browser.setBrowserOption("Mute", true);
  browser.endUpdate();
  await browser.loadComponents(browser.getProfile("Full"));
  emit({
    ready: true,
    version: X3D.BROWSER_VERSION,
    seconds: (performance.now() - start) / 1e3,
    messages: messages.splice(0),
  });
  for (const item of list) {
    await job(browser, item, timeout);
    // let the browser process (and so release) the events the file queued
    await browser.nextFrame();
  }
  emit({ done: true });
  process.exit(0);
}

main().catch((error) => {
  fs.writeSync(2, `summarize.js: ${error?.stack ?? error}\n`);
  process.exit(2);
});
