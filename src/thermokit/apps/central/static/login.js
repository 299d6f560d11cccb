// The login page: POST /api/login, then to the dashboard. No inline script (CSP).
"use strict";
document.getElementById("login-form").addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const error = document.getElementById("login-error");
  const button = document.getElementById("login-button");
  error.hidden = true;
  button.disabled = true;
  try {
    const resp = await fetch("/api/login", {
      method: "POST",
      headers: {"Content-Type": "application/json"},
      body: JSON.stringify({
        username: document.getElementById("username").value,
        password: document.getElementById("password").value,
      }),
    });
    if (resp.ok) {
      window.location.assign("/");
      return;
    }
    let detail = `login failed (HTTP ${resp.status})`;
    try { detail = (await resp.json()).detail || detail; } catch (_e) { /* not JSON */ }
    error.textContent = detail;
    error.hidden = false;
  } catch (e) {
    error.textContent = `the central does not answer: ${e}`;
    error.hidden = false;
  } finally {
    button.disabled = false;
  }
});
