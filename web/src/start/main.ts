// Start page entry: load the list, wire the upload form.
import { listDatasets } from "./api";
import { DatasetList } from "./list";
import { setupUpload } from "./upload";

export function startPage(doc: Document): void {
  const list = new DatasetList(
    doc.getElementById("datasets") as HTMLUListElement,
    doc.getElementById("empty") as HTMLElement,
  );
  setupUpload(doc, (d) => list.upsert(d));
  listDatasets()
    .then((all) => list.setAll(all))
    .catch((e: Error) => {
      const empty = doc.getElementById("empty") as HTMLElement;
      empty.hidden = false;
      empty.textContent = `Could not load the datasets: ${e.message}`;
    });
}
