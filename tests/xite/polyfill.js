"use strict";
// X_ITE 15 names Float16Array when it loads, and Node 20 has none; X_ITE itself falls back to
// Uint16Array where it can see the global. Preload this for x3d-tidy:
//   node --require ./polyfill.js node_modules/x3d-tidy/bin/x3d-tidy.js -i IN -o OUT
globalThis.Float16Array ??= Uint16Array;
