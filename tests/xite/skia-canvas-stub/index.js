"use strict";
/*
 * Stand-in for skia-canvas, whose install script downloads a native binary from GitHub.
 *
 * x_ite-node asks it for one thing: HTMLCanvasElement.getContext("2d") returns
 * `new Canvas().getContext("2d")`, with `canvas.toDataURL = canvas.toURLSync`. X_ITE draws
 * textures and text with that context; reading and converting worlds never needs the pixels, so
 * here every drawing call does nothing and reads give blank pixels.
 */

// a 1x1 transparent PNG
const PIXEL =
  "data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNkYPhfDwAChwGA60e6kgAAAABJRU5ErkJggg==";

function pixels(width, height) {
  const w = Math.max(0, Math.floor(width) || 0);
  const h = Math.max(0, Math.floor(height) || 0);
  return { width: w, height: h, data: new Uint8ClampedArray(4 * w * h) };
}

function context2d(canvas) {
  const known = {
    canvas,
    getImageData: (x, y, width, height) => pixels(width, height),
    createImageData: (width, height) => pixels(width, height),
    measureText: (text) => ({
      width: String(text).length,
      actualBoundingBoxAscent: 0,
      actualBoundingBoxDescent: 0,
      actualBoundingBoxLeft: 0,
      actualBoundingBoxRight: 0,
    }),
    createLinearGradient: () => ({ addColorStop() {} }),
    createRadialGradient: () => ({ addColorStop() {} }),
    createConicGradient: () => ({ addColorStop() {} }),
    createPattern: () => ({}),
    getTransform: () => ({ a: 1, b: 0, c: 0, d: 1, e: 0, f: 0 }),
    isPointInPath: () => false,
    isPointInStroke: () => false,
  };
  const nothing = () => undefined;
  return new Proxy(known, {
    // any other method (fillRect, drawImage, save, ...) does nothing; not a thenable
    get: (target, key) =>
      key in target || typeof key === "symbol" || key === "then" ? target[key] : nothing,
    set: (target, key, value) => {
      target[key] = value; // fillStyle, font, ...
      return true;
    },
  });
}

class Canvas {
  constructor(width = 300, height = 150) {
    this.width = width;
    this.height = height;
  }

  getContext() {
    this.context ??= context2d(this);
    return this.context;
  }

  toURLSync() {
    return PIXEL;
  }

  toDataURL() {
    return PIXEL;
  }

  toBufferSync() {
    return Buffer.alloc(0);
  }

  async toBuffer() {
    return Buffer.alloc(0);
  }
}

module.exports = { Canvas };
