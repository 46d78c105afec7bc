// The mark categories and limits of schema/annotations.json, shared with the
// service and the server renderer.
import schema from "../../../schema/annotations.json";

export interface Category {
  id: string;
  label: string;
  colour: string;
}

export const CATEGORIES: readonly Category[] = schema.categories;
export const DEFAULT_CATEGORY: string = schema.defaultCategory;
export const LIMITS = schema.limits;

export function category(id: string): Category {
  return CATEGORIES.find((c) => c.id === id) ?? { id, label: id, colour: "#777777" };
}
