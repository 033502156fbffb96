// The demo's build and local server. The bundled sample (one LM-O frame: RGB, depth, camera,
// ground truth, 8 models; ../shared/data/bop_lmo_sample, or $REALREG_DATA/bop_lmo_sample) is
// served read-only under /sample/ by the dev and preview servers — it is not copied into the
// repository or the build.
import { createReadStream, statSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const data = process.env.REALREG_DATA ?? path.resolve(here, "../../shared/data");
const sample = path.join(data, "bop_lmo_sample");
const TYPES = { ".png": "image/png", ".json": "application/json", ".ply": "application/octet-stream", ".md": "text/plain; charset=utf-8" };

function serveSample() {
  const middleware = (req, res, next) => {
    const url = new URL(req.url ?? "/", "http://127.0.0.1");
    if (!url.pathname.startsWith("/sample/")) return next();
    const file = path.resolve(sample, "." + decodeURIComponent(url.pathname.slice("/sample".length)));
    let size = -1;
    try {
      if (file.startsWith(sample) && statSync(file).isFile()) size = statSync(file).size;
    } catch {}
    if (size < 0) {
      res.statusCode = 404;
      res.end(`not found: ${url.pathname}`);
      return;
    }
    res.setHeader("content-type", TYPES[path.extname(file)] ?? "application/octet-stream");
    res.setHeader("content-length", size);
    createReadStream(file).pipe(res);
  };
  return {
    name: "realreg-sample",
    configureServer: (s) => void s.middlewares.use(middleware),
    configurePreviewServer: (s) => void s.middlewares.use(middleware),
  };
}

export default {
  // Keep the package out of dependency pre-bundling, so its `new URL("./wasm/…",
  // import.meta.url)` assets and its Worker stay next to it (pkg/README.md).
  optimizeDeps: { exclude: ["realreg"] },
  plugins: [serveSample()],
  build: { target: "es2022" },
  worker: { format: "es" },
  preview: { port: Number(process.env.PORT ?? 5173) },
  server: { port: Number(process.env.PORT ?? 5173), host: "127.0.0.1" },
};
