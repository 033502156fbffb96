/** Environment detection and node built-ins without static `node:` imports (so bundlers
 * for browsers never see them). */

export const isNode: boolean =
  typeof process !== "undefined" && typeof process.versions === "object" && !!process.versions?.node;

declare const process: {
  versions: { node?: string };
  getBuiltinModule?: (name: string) => unknown;
};

/** A node built-in module (`fs`, `url`, `worker_threads`); node ≥ 20.16. */
export async function nodeBuiltin<T>(name: string): Promise<T> {
  const get = process.getBuiltinModule;
  if (get) return get(`node:${name}`) as T;
  return (await import(/* @vite-ignore */ `node:${name}`)) as T;
}

export function nodeBuiltinSync<T>(name: string): T | undefined {
  if (!isNode) return undefined;
  return process.getBuiltinModule?.(`node:${name}`) as T | undefined;
}

interface NodeFs {
  readFileSync(path: string | URL): Uint8Array;
  promises: { readFile(path: string | URL): Promise<Uint8Array> };
  existsSync(path: string | URL): boolean;
}

export function nodeFs(): NodeFs | undefined {
  return nodeBuiltinSync<NodeFs>("fs");
}

/** Reads a file URL in node. */
export async function readFileUrl(url: URL): Promise<Uint8Array> {
  const fs = nodeFs() ?? (await nodeBuiltin<NodeFs>("fs"));
  return fs.promises.readFile(url);
}

/** Yields to the event loop (so a Worker can receive an abort message between stages). */
export function yieldToEventLoop(): Promise<void> {
  return new Promise((resolve) => setTimeout(resolve, 0));
}

/** Whether `navigator.gpu` exists (WebGPU in a secure browser context). */
export function hasWebGpu(): boolean {
  const nav = (globalThis as { navigator?: { gpu?: unknown } }).navigator;
  return !!nav && !!nav.gpu;
}
