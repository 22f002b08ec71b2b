// Form helpers: a labelled field with an error slot, and putting a server
// validation error (`{error, field}`) next to the field it names.

import { h } from './util.js';

/** A labelled control with an error slot `[data-error-for=key]`. */
export function field(key, label, control, hint) {
  control.id ||= `f-${key}`;
  control.name ||= key;
  return h(
    'div',
    { class: 'field', dataset: { field: key } },
    h('label', { for: control.id }, label),
    control,
    hint ? h('small', { class: 'hint' }, hint) : null,
    h('div', { class: 'field-error', dataset: { errorFor: key }, role: 'alert' }),
  );
}

export function clearErrors(form) {
  for (const el of form.querySelectorAll('[data-error-for]')) el.textContent = '';
  for (const el of form.querySelectorAll('.invalid')) el.classList.remove('invalid');
}

/**
 * Shows `message` next to the field that `serverField` names. `resolve(serverField)`
 * maps the server's path (`config.episodes`, `tags[0]`, `speeds_mps[1]`) to a form
 * key; unknown fields go to the form-level slot `_form`.
 */
export function showError(form, serverField, message, resolve) {
  const key = (serverField && resolve(serverField)) || '_form';
  let slot = form.querySelector(`[data-error-for="${key}"]`);
  if (!slot) slot = form.querySelector('[data-error-for="_form"]');
  slot.textContent = message;
  const wrapper = slot.closest('.field');
  wrapper?.classList.add('invalid');
  wrapper?.querySelector('input, select, textarea')?.focus();
}
