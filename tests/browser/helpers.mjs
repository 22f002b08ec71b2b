// Shared by the browser tests: the real server binary on port 0 with a fresh
// database, headless Debian Chromium, screenshots at 1366x768.

import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { createInterface } from 'node:readline';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

export const root = fileURLToPath(new URL('../../', import.meta.url));
export const screenshotDir = `${root}tests/browser/screenshots`;
export const serverBin = process.env.LANDING_LAB_BIN ?? `${root}target/debug/landing-lab`;
export const chromiumPath = process.env.CHROMIUM_PATH ?? '/usr/bin/chromium';
export const VIEWPORT = { width: 1366, height: 768 };

/**
 * Starts `landing-lab serve --port 0` on a fresh database, serving `webDir` (the checkout's
 * web/ unless given); resolves `url` with the address it prints.
 */
export function startServer(extraArgs = [], { webDir = 'web' } = {}) {
  assert.ok(existsSync(serverBin), `${serverBin} is missing: cargo build --bin landing-lab (or set LANDING_LAB_BIN)`);
  const dbDir = mkdtempSync(join(tmpdir(), 'landing-lab-test-'));
  const child = spawn(serverBin, ['serve', '--port', '0', '--web-dir', webDir, '--db', join(dbDir, 'test.db'), ...extraArgs], {
    cwd: root,
    stdio: ['ignore', 'pipe', 'pipe'],
  });
  let stderr = '';
  child.stderr.on('data', (chunk) => {
    stderr += chunk;
  });
  const url = new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`no "listening on" line within 30 s; stderr:\n${stderr}`)), 30_000);
    createInterface({ input: child.stdout }).on('line', (line) => {
      const match = line.match(/listening on (http:\/\/127\.0\.0\.1:\d+)/);
      if (match) {
        clearTimeout(timer);
        resolve(match[1]);
      }
    });
    child.on('exit', (code, signal) => {
      clearTimeout(timer);
      reject(new Error(`server exited early (code ${code}, signal ${signal}); stderr:\n${stderr}`));
    });
  });
  return { child, url, dbDir };
}

export async function launchBrowser() {
  mkdirSync(screenshotDir, { recursive: true });
  return chromium.launch({
    executablePath: chromiumPath,
    headless: true,
    // WebGL through ANGLE's SwiftShader rather than --disable-gpu's default path: that path
    // composited a 2D canvas lying over the WebGL view (the live view's camera panel) as a
    // transparent hole, mirrored top to bottom, in every screenshot.
    args: ['--headless', '--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run', '--disable-quic'],
  });
}

/** JSON over HTTP against the test server (a mutating request says JSON even without a body, as the server requires). */
export async function apiCall(baseUrl, method, path, body) {
  const response = await fetch(`${baseUrl}${path}`, {
    method,
    headers: body === undefined && method === 'GET' ? {} : { 'Content-Type': 'application/json' },
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const text = await response.text();
  return { status: response.status, body: text ? JSON.parse(text) : null };
}

/** Polls `fn` every 250 ms until it returns something truthy, which it returns. */
export async function waitFor(what, fn, timeoutMs = 120_000) {
  const start = Date.now();
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() - start > timeoutMs) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 250));
  }
}
