import { defineConfig } from "vitest/config";
import { fileURLToPath } from "node:url";

const root = fileURLToPath(new URL(".", import.meta.url));

// The web app lives in web/; shaders/ sits beside it and is shared with the
// Python renderer, so Vite must be allowed to read the repository root.
export default defineConfig({
  root: "web",
  base: "/",
  server: { fs: { allow: [root] } },
  build: {
    outDir: "dist",
    emptyOutDir: true,
    sourcemap: true,
    // Two pages: the start page (dataset list, upload) and the viewer.
    rollupOptions: {
      input: {
        index: fileURLToPath(new URL("web/index.html", import.meta.url)),
        view: fileURLToPath(new URL("web/view.html", import.meta.url)),
      },
    },
  },
  test: {
    root: ".",
    include: ["web/test/**/*.test.ts"],
    environment: "node",
  },
});
