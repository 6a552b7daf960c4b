// The API's interactive documentation (Swagger UI from npm, served by the app: no CDN, no
// inline script under the page's Content-Security-Policy).
/* global SwaggerUIBundle */
window.ui = SwaggerUIBundle({
  url: "/api/v1/openapi.json",
  dom_id: "#swagger-ui",
  deepLinking: true,
  presets: [SwaggerUIBundle.presets.apis],
  layout: "BaseLayout",
});
