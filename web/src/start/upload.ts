// The upload form: file picker or drag and drop, upload progress, then the new row.
import { type Uploaded, uploadDataset } from "./api";
import { formatBytes, uploadFraction } from "./format";

export function setupUpload(doc: Document, onUploaded: (d: Uploaded) => void): void {
  const form = doc.getElementById("upload-form") as HTMLFormElement;
  const zone = doc.getElementById("dropzone") as HTMLDivElement;
  const input = doc.getElementById("file") as HTMLInputElement;
  const name = doc.getElementById("name") as HTMLInputElement;
  const seaLevel = doc.getElementById("sea-level") as HTMLInputElement;
  const button = doc.getElementById("upload-button") as HTMLButtonElement;
  const status = doc.getElementById("upload-status") as HTMLDivElement;
  const bar = doc.getElementById("upload-progress") as HTMLProgressElement;
  const text = doc.getElementById("upload-text") as HTMLSpanElement;
  let chosen: File | null = null;

  const choose = (file: File | null) => {
    chosen = file;
    button.disabled = !file;
    zone.classList.toggle("chosen", !!file);
    const label = zone.querySelector("strong");
    if (label) label.textContent = file ? `${file.name} (${formatBytes(file.size)})` : "Drop a mesh or grid here";
  };

  input.addEventListener("change", () => choose(input.files?.[0] ?? null));
  zone.addEventListener("keydown", (e) => {
    if (e.key === "Enter" || e.key === " ") input.click();
  });
  for (const type of ["dragenter", "dragover"]) {
    zone.addEventListener(type, (e) => {
      e.preventDefault();
      zone.classList.add("over");
    });
  }
  for (const type of ["dragleave", "drop"]) {
    zone.addEventListener(type, () => zone.classList.remove("over"));
  }
  zone.addEventListener("drop", (e) => {
    e.preventDefault();
    const file = e.dataTransfer?.files?.[0];
    if (file) choose(file);
  });

  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    if (!chosen) return;
    const file = chosen;
    button.disabled = true;
    status.hidden = false;
    status.classList.remove("error");
    bar.value = 0;
    text.textContent = `uploading ${file.name}...`;
    try {
      const d = await uploadDataset(file, { name: name.value.trim(), seaLevel: seaLevel.value.trim() },
        (loaded, total) => {
          bar.value = uploadFraction(loaded, total);
          text.textContent = `uploading ${file.name}: ${formatBytes(loaded)} of ${formatBytes(total || file.size)}`;
        });
      text.textContent = `${file.name} uploaded; converting`;
      bar.value = 1;
      form.reset();
      choose(null);
      onUploaded(d);
    } catch (err) {
      status.classList.add("error");
      text.textContent = (err as Error).message;
      button.disabled = false;
    }
  });
}
