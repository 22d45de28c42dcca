// Small helpers for building the panels without a framework.

type Attrs = Record<string, string | number | boolean | undefined>;

export function el<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attrs: Attrs = {},
  ...children: (Node | string | null | undefined)[]
): HTMLElementTagNameMap[K] {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === false) continue;
    if (k === "text") e.textContent = String(v);
    else if (k === "class") e.className = String(v);
    else e.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children) {
    if (c === null || c === undefined) continue;
    e.append(typeof c === "string" ? document.createTextNode(c) : c);
  }
  return e;
}

export function section(title: string, ...children: (Node | null)[]): HTMLElement {
  return el("section", { class: "box" }, el("h2", { text: title }), ...children);
}

export function setStatus(text: string, kind: "info" | "ok" | "error" = "info"): void {
  const s = document.getElementById("status")!;
  s.textContent = text;
  s.className = kind;
}
