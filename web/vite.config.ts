import { defineConfig } from "vitest/config";

// The page is served under /TOKEN/ by python/handhold/server: every asset URL must be
// relative ("./assets/...") so that it carries the token too.
export default defineConfig({
  base: "./",
  build: {
    outDir: "../python/handhold/server/static",
    emptyOutDir: true,
    chunkSizeWarningLimit: 1200,
  },
  test: {
    include: ["test/**/*.test.ts"],
    environment: "node",
  },
});
