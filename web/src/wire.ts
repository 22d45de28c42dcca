// The binary forms the server sends: the mesh (api/mesh) and base64 arrays (hand meshes
// and posed vertices in api/hand and api/grasp).

export interface MeshData {
  positions: Float32Array; // (n, 3) object space, metres, +Y up
  indices: Uint32Array; // (m, 3)
  part: Int32Array; // (m,) tube id, -1 for a body
  rgb: Uint8Array; // (m, 3) the PNG palette
}

/** Decode api/mesh: u32 n, u32 m, f32 positions, u32 indices, i32 part, u8 rgb. */
export function decodeMesh(buffer: ArrayBuffer): MeshData {
  if (buffer.byteLength < 8) throw new Error("mesh data is truncated (no header)");
  const head = new Uint32Array(buffer, 0, 2);
  const n = head[0];
  const m = head[1];
  const need = 8 + n * 12 + m * 12 + m * 4 + m * 3;
  if (buffer.byteLength !== need) {
    throw new Error(`mesh data is ${buffer.byteLength} bytes, expected ${need} for ${n} vertices and ${m} faces`);
  }
  let off = 8;
  const positions = new Float32Array(buffer, off, n * 3);
  off += n * 12;
  const indices = new Uint32Array(buffer, off, m * 3);
  off += m * 12;
  const part = new Int32Array(buffer, off, m);
  off += m * 4;
  const rgb = new Uint8Array(buffer, off, m * 3);
  return { positions, indices, part, rgb };
}

function bytesOf(b64: string): ArrayBuffer {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out.buffer;
}

export function f32(b64: string): Float32Array {
  return new Float32Array(bytesOf(b64));
}

export function u32(b64: string): Uint32Array {
  return new Uint32Array(bytesOf(b64));
}


export function u16(b64: string): Uint16Array {
  return new Uint16Array(bytesOf(b64));
}

export function i8(b64: string): Int8Array {
  return new Int8Array(bytesOf(b64));
}
