// Calls to the server. Every URL is relative to the page (which is served under
// /TOKEN/), so each request carries the launch token.

import type { SessionJson } from "./types";

export class ApiError extends Error {
  constructor(message: string, readonly status: number, readonly body: unknown) {
    super(message);
  }
}

async function check(r: Response): Promise<Response> {
  if (r.ok) return r;
  let body: unknown = null;
  let message = `${r.status} ${r.statusText}`;
  try {
    body = await r.clone().json();
    const err = (body as { error?: string }).error;
    if (typeof err === "string") message = err;
  } catch {
    message = (await r.text()) || message;
  }
  throw new ApiError(message, r.status, body);
}

export async function getJson<T>(url: string): Promise<T> {
  return (await check(await fetch(url))).json() as Promise<T>;
}

export async function postJson<T>(url: string, body: unknown, acceptStatus: number[] = []): Promise<T> {
  const r = await fetch(url, {
    method: "POST",
    headers: { "content-type": "application/json" },
    body: JSON.stringify(body),
  });
  if (acceptStatus.includes(r.status)) return r.json() as Promise<T>;
  return (await check(r)).json() as Promise<T>;
}

export async function getBytes(url: string): Promise<ArrayBuffer> {
  return (await check(await fetch(url))).arrayBuffer();
}

export function session(): Promise<SessionJson> {
  return getJson<SessionJson>("api/session");
}

export function fileUrl(path: string): string {
  return `api/file?path=${encodeURIComponent(path)}`;
}
