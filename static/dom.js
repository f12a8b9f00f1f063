// Building the pages from server data without markup: every value goes in
// as text (textContent), never through innerHTML, so nothing the server
// stores — ids, names, file headers — can become script on a page.

/** An element with a class (optional) and children: strings become text. */
export function el(tag, cls, ...children) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c ?? '')));
  return e;
}

/** A table row of text cells; `cls` per cell (optional). */
export function row(cells, cls = []) {
  return el('tr', null, ...cells.map((c, i) => el('td', cls[i] ?? null, c)));
}

/** Replace a container's children. */
export function fill(container, children) {
  container.replaceChildren(...children);
}
