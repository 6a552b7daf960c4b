// The dashboard shell: who is logged in, the navigation and a path router.
import { ApiError, logout, me } from "./api.js";
import { h, problemView } from "./dom.js";

const ROUTES = [
  [/^\/login$/, "login"],
  [/^\/(analyses)?$/, "analyses"],
  [/^\/analyses\/(\d+)$/, "analysis"],
  [/^\/analyses\/(\d+)\/report$/, "report"],
  [/^\/compare$/, "compare"],
  [/^\/trajectories$/, "trajectories"],
  [/^\/trajectories\/(\d+)$/, "trajectory"],
  [/^\/systems$/, "systems"],
  [/^\/systems\/(\d+)$/, "system"],
  [/^\/parameter-sets$/, "parameter_sets"],
  [/^\/parameter-sets\/(\d+)$/, "parameter_set"],
  [/^\/identification$/, "identification"],
  [/^\/identification\/(\d+)$/, "identification_run"],
  [/^\/reviews$/, "reviews"],
];

const ctx = { user: null, navigate };
let cleanup = null;

export function navigate(path, { replace = false } = {}) {
  if (replace) history.replaceState(null, "", path);
  else history.pushState(null, "", path);
  route();
}

async function route() {
  const path = location.pathname.replace(/\/+$/, "") || "/";
  const main = document.getElementById("main");
  if (cleanup) { try { cleanup(); } catch { /* page already gone */ } cleanup = null; }
  if (!ctx.user && path !== "/login") {
    try {
      ctx.user = await me();
    } catch (e) {
      if (e instanceof ApiError && e.status === 401) {
        const next = encodeURIComponent(location.pathname + location.search);
        return navigate(`/login?next=${next}`, { replace: true });
      }
      main.replaceChildren(problemView(e));
      return;
    }
  }
  showHeader(path !== "/login");
  let name = "notfound", params = [];
  for (const [re, page] of ROUTES) {
    const m = path.match(re);
    if (m) { name = page; params = m.slice(1); break; }
  }
  document.querySelectorAll("[data-nav]").forEach((a) => {
    const on = path.startsWith("/" + a.dataset.nav) || (path === "/" && a.dataset.nav === "analyses");
    a.toggleAttribute("aria-current", on);
    if (on) a.setAttribute("aria-current", "page");
  });
  if (name === "notfound") {
    main.replaceChildren(h("div", { class: "empty" }, h("h1", {}, "Page not found"),
      h("p", {}, "There is no page at ", h("code", {}, path), ". ", h("a", { href: "/analyses", "data-link": true }, "Go to the analyses"), ".")));
    return;
  }
  const root = h("div", { class: `page page-${name}` });
  main.replaceChildren(root);
  try {
    const mod = await import(`./pages/${name}.js`);
    cleanup = (await mod.render(root, params, ctx)) || null;
  } catch (e) {
    if (e instanceof ApiError && e.status === 401) { ctx.user = null; return navigate("/login", { replace: true }); }
    if (!(e instanceof ApiError)) console.error(e); // a bug of ours: visible in the console too
    root.replaceChildren(e instanceof ApiError ? problemView(e) : h("div", { class: "problem", role: "alert" },
      h("p", {}, h("strong", {}, "This page could not be shown: "), String(e.message || e))),
    h("p", {}, h("a", { href: "/analyses", "data-link": true }, "← Back to the analyses")));
  }
}

function showHeader(on) {
  document.querySelector("header.top").hidden = !on;
  if (on && ctx.user) document.getElementById("who").textContent = `${ctx.user.username} (${ctx.user.role})`;
}

document.addEventListener("click", (e) => {
  const a = e.target.closest("a[data-link]");
  if (!a || e.ctrlKey || e.metaKey || e.shiftKey || e.button !== 0) return;
  e.preventDefault();
  navigate(a.getAttribute("href"));
});
window.addEventListener("popstate", route);
document.getElementById("logout").addEventListener("click", async () => {
  try { await logout(); } finally { ctx.user = null; navigate("/login"); }
});
route();
