import { describe, expect, it } from "vitest";
import { decodeMesh, f32, u32 } from "../src/wire";

function b64(a: ArrayBufferLike): string {
  return btoa(String.fromCharCode(...new Uint8Array(a)));
}

function meshBytes(n: number, m: number, extra = 0): ArrayBuffer {
  const buf = new ArrayBuffer(8 + n * 12 + m * 19 + extra);
  new Uint32Array(buf, 0, 2).set([n, m]);
  new Float32Array(buf, 8, n * 3).set(Array.from({ length: n * 3 }, (_, i) => i / 2));
  new Uint32Array(buf, 8 + n * 12, m * 3).set([0, 1, 2]);
  new Int32Array(buf, 8 + n * 12 + m * 12, m).set([-1]);
  new Uint8Array(buf, 8 + n * 12 + m * 16, m * 3).set([10, 20, 30]);
  return buf;
}

describe("wire formats", () => {
  it("decodes the mesh layout the server writes", () => {
    const d = decodeMesh(meshBytes(3, 1));
    expect(Array.from(d.positions.slice(0, 4))).toEqual([0, 0.5, 1, 1.5]);
    expect(Array.from(d.indices)).toEqual([0, 1, 2]);
    expect(Array.from(d.part)).toEqual([-1]);
    expect(Array.from(d.rgb)).toEqual([10, 20, 30]);
  });

  it("refuses truncated or padded data", () => {
    expect(() => decodeMesh(new ArrayBuffer(4))).toThrow("mesh data is truncated (no header)");
    expect(() => decodeMesh(meshBytes(3, 1, 4))).toThrow("mesh data is 67 bytes, expected 63 for 3 vertices and 1 faces");
  });

  it("decodes base64 arrays", () => {
    expect(Array.from(f32(b64(new Float32Array([1.5, -2]).buffer)))).toEqual([1.5, -2]);
    expect(Array.from(u32(b64(new Uint32Array([7, 8]).buffer)))).toEqual([7, 8]);
  });
});
