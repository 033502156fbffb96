// A tiny static server for the browser test, on 127.0.0.1 only (a secure context, so
// navigator.gpu exists): / → tests/browser, /dist/ → pkg/dist, /data/ → the shared data.
import { createServer } from "node:http";
import { createReadStream, statSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, "../..");
const TYPES = {
  ".html": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".mjs": "text/javascript; charset=utf-8",
  ".wasm": "application/wasm",
  ".json": "application/json",
  ".png": "image/png",
};

export function serve(dataDir, port = 0) {
  const mounts = [
    ["/dist/", path.join(root, "pkg/dist")],
    ["/data/", dataDir],
    ["/", here],
  ];
  const server = createServer((req, res) => {
    const url = new URL(req.url, "http://127.0.0.1");
    const pathname = decodeURIComponent(url.pathname === "/" ? "/index.html" : url.pathname);
    const [prefix, dir] = mounts.find(([p]) => pathname.startsWith(p));
    const file = path.resolve(dir, "." + pathname.slice(prefix.length - 1));
    let size = -1;
    try {
      if (file.startsWith(dir) && statSync(file).isFile()) size = statSync(file).size;
    } catch {}
    if (size < 0) {
      res.writeHead(404, { "content-type": "text/plain" }).end(`not found: ${pathname}`);
      return;
    }
    res.writeHead(200, {
      "content-type": TYPES[path.extname(file)] ?? "application/octet-stream",
      "content-length": size,
      "cache-control": "no-store",
    });
    createReadStream(file).pipe(res);
  });
  return new Promise((resolve) => server.listen(port, "127.0.0.1", () => resolve(server)));
}
