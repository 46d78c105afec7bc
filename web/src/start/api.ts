// The service's dataset API, as the start page uses it.

export type Status = "queued" | "building" | "ready" | "failed";

export interface Dataset {
  id: string;
  name: string;
  filename: string;
  size_bytes: number;
  status: Status;
  progress: number;
  stage: string | null;
  error: string | null;
  summary: Record<string, unknown> | null;
  origin: string;
  created_at: string | null;
  links: { view: string; tileset: string; events: string; thumbnail: string };
}

async function failure(res: Response): Promise<Error> {
  try {
    const body = (await res.json()) as { detail?: unknown };
    if (typeof body.detail === "string") return new Error(body.detail);
  } catch {
    // not JSON: fall through to the status line
  }
  return new Error(`${res.status} ${res.statusText}`);
}

export async function listDatasets(): Promise<Dataset[]> {
  const res = await fetch("/api/datasets", { headers: { Accept: "application/json" } });
  if (!res.ok) throw await failure(res);
  const body = (await res.json()) as { datasets: Dataset[] };
  return body.datasets;
}

export async function deleteDataset(id: string): Promise<void> {
  const res = await fetch(`/api/datasets/${encodeURIComponent(id)}`, { method: "DELETE" });
  if (!res.ok && res.status !== 404) throw await failure(res);
}

/** Upload with progress (fetch cannot report upload progress; XHR can). */
export function uploadDataset(
  file: File,
  fields: { name?: string; seaLevel?: string },
  onProgress: (loaded: number, total: number) => void,
): Promise<Dataset> {
  return new Promise((resolve, reject) => {
    const form = new FormData();
    form.append("file", file, file.name);
    if (fields.name) form.append("name", fields.name);
    if (fields.seaLevel) form.append("sea_level", fields.seaLevel);
    const xhr = new XMLHttpRequest();
    xhr.open("POST", "/api/datasets");
    xhr.responseType = "json";
    xhr.upload.onprogress = (e) => onProgress(e.loaded, e.lengthComputable ? e.total : 0);
    xhr.onerror = () => reject(new Error("network error during upload"));
    xhr.onload = () => {
      const body = xhr.response as (Dataset & { detail?: string }) | null;
      if (xhr.status === 202 && body) resolve(body);
      else reject(new Error(body?.detail ?? `upload failed: HTTP ${xhr.status}`));
    };
    xhr.send(form);
  });
}

/** Follow a dataset's server-sent events until it is ready, failed or deleted. */
export function followDataset(
  id: string,
  onUpdate: (d: Dataset) => void,
  onGone: () => void,
): () => void {
  const source = new EventSource(`/api/datasets/${encodeURIComponent(id)}/events`);
  const update = (e: MessageEvent<string>) => onUpdate(JSON.parse(e.data) as Dataset);
  source.addEventListener("progress", update);
  for (const name of ["ready", "failed"]) {
    source.addEventListener(name, (e) => {
      update(e as MessageEvent<string>);
      source.close();
    });
  }
  source.addEventListener("deleted", () => {
    source.close();
    onGone();
  });
  return () => source.close();
}
