import { describe, expect, it } from "vitest";
import { formatBytes, statusText, summaryText, uploadFraction } from "../src/start/format";

describe("start page formatting", () => {
  it("formats sizes with binary multiples", () => {
    expect(formatBytes(0)).toBe("0 B");
    expect(formatBytes(1023)).toBe("1023 B");
    expect(formatBytes(1536)).toBe("1.50 KB");
    expect(formatBytes(20 * 1024 * 1024)).toBe("20.0 MB");
    expect(formatBytes(-1)).toBe("?");
  });

  it("says what a dataset is doing", () => {
    expect(statusText({ status: "building", progress: 0.416, stage: "tiling", error: null })).toBe(
      "building 42 % (tiling)",
    );
    expect(statusText({ status: "failed", progress: 0, stage: null, error: "bad header" })).toBe(
      "failed: bad header",
    );
    expect(statusText({ status: "queued", progress: 0, stage: null, error: null })).toBe("queued");
  });

  it("summarises a build", () => {
    expect(summaryText({ triangles: 2000000, tiles: 85, bytes: 10 * 1024 * 1024 })).toBe(
      "2,000,000 triangles, 85 tiles, 10.0 MB of tiles",
    );
    expect(summaryText({ triangles: 20, tiles: 1 })).toBe("20 triangles, 1 tile");
    expect(summaryText(null)).toBe("");
  });

  it("clamps upload progress", () => {
    expect(uploadFraction(5, 10)).toBe(0.5);
    expect(uploadFraction(5, 0)).toBe(0);
    expect(uploadFraction(20, 10)).toBe(1);
  });
});
