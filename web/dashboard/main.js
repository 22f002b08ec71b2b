// Dashboard entry: a hash router over the pages. `#/` runs, `#/runs/ID` one
// run, `#/compare?groups=1,2;3,4` comparison, `#/studies` and `#/studies/ID` studies, `#/hparams?diff=1,2` hyperparameters. Each page module exports
// `mount(root, params) -> cleanup`, which stops its polling and event streams.

import * as runsPage from './runs.js';
import * as runPage from './run.js';
import * as comparePage from './compare.js';
import * as hparamsPage from './hparams.js';
import * as studiesPage from './studies.js';
import { setToken, token } from './api.js';
import { h } from './util.js';

const root = document.getElementById('app');
let cleanup = null;

function route() {
  const hash = window.location.hash.replace(/^#/, '') || '/';
  const [path, query = ''] = hash.split('?');
  const params = new URLSearchParams(query);
  // run.html?id=ID lands here too (served as index.html by the server's fallback).
  const legacyId = new URLSearchParams(window.location.search).get('id');
  let match;
  if ((match = path.match(/^\/runs\/(\d+)$/))) return { page: runPage, name: 'run', params: { id: Number(match[1]), ...Object.fromEntries(params) } };
  if ((match = path.match(/^\/studies\/(\d+)$/))) return { page: studiesPage, name: 'study', params: { id: Number(match[1]) } };
  if (path === '/studies') return { page: studiesPage, name: 'studies', params: {} };
  if (path === '/hparams') return { page: hparamsPage, name: 'hparams', params: Object.fromEntries(params) };
  if (path === '/compare') return { page: comparePage, name: 'compare', params: Object.fromEntries(params) };
  if (legacyId && /^\d+$/.test(legacyId)) return { page: runPage, name: 'run', params: { id: Number(legacyId) } };
  return { page: runsPage, name: 'runs', params: Object.fromEntries(params) };
}

async function render() {
  if (cleanup) {
    try {
      cleanup();
    } catch (e) {
      console.warn(e);
    }
  }
  cleanup = null;
  const { page, name, params } = route();
  for (const a of document.querySelectorAll('[data-nav]')) a.classList.toggle('active', a.dataset.nav === ({ run: 'runs', study: 'studies' }[name] ?? name));
  root.replaceChildren();
  document.body.dataset.page = name;
  try {
    cleanup = await page.mount(root, params);
  } catch (e) {
    root.replaceChildren(h('p', { class: 'error' }, `Cannot show this page: ${e.message}`));
  }
}

document.getElementById('token-button').addEventListener('click', () => {
  const value = window.prompt('Bearer token of this server (empty to clear):', token());
  if (value !== null) setToken(value.trim());
});

window.addEventListener('hashchange', render);
render();
