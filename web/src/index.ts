// Start page: dataset list with live progress, upload form.
import "./start/start.css";
import { startPage } from "./start/main";

startPage(document);
