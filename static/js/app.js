// BioGlove pages: show UTC timestamps in the browser's local time and tell the date filters the
// browser's time zone. Loaded as a file (the Content-Security-Policy forbids inline scripts).
(function () {
  'use strict';
  var fmt = { dateStyle: 'short', timeStyle: 'short' };
  function localise(root) {
    if (!root || !root.querySelectorAll) { return; }
    root.querySelectorAll('time[datetime]').forEach(function (el) {
      if (el.getAttribute('data-local') === '1') { return; }
      var iso = el.getAttribute('datetime');
      var d = new Date(iso);
      if (isNaN(d.getTime())) { return; }
      el.textContent = d.toLocaleString(undefined, fmt);
      el.title = iso.replace('T', ' ').replace('Z', ' UTC');
      el.setAttribute('data-local', '1');
    });
    root.querySelectorAll('input[data-tz]').forEach(function (el) {
      el.value = String(new Date().getTimezoneOffset());
    });
    root.querySelectorAll('input[data-tz-of]').forEach(offsetOfDate);
  }
  // The UTC offset on the chosen date itself: across a change of daylight saving time it differs
  // from today's, and local midnight of that date moves by an hour.
  function offsetOfDate(hidden) {
    var input = document.getElementById(hidden.getAttribute('data-tz-of'));
    var m = input && /^(\d{4})-(\d{2})-(\d{2})$/.exec(input.value);
    hidden.value = m ? String(new Date(+m[1], +m[2] - 1, +m[3]).getTimezoneOffset()) : '';
  }
  // Runs before htmx's delayed request reads the form.
  document.addEventListener('input', function (e) {
    var t = e.target;
    if (!t || !t.id) { return; }
    var id = window.CSS && CSS.escape ? CSS.escape(t.id) : t.id;
    document.querySelectorAll('input[data-tz-of="' + id + '"]').forEach(offsetOfDate);
  });
  // Signing out with evaluations still in this browser's outbox asks first; they are kept either
  // way and sent when this user signs in again.
  document.addEventListener('submit', function (e) {
    var form = e.target;
    if (!form || !form.hasAttribute('data-outbox-user') || form.getAttribute('data-confirmed') === '1') { return; }
    e.preventDefault();
    var go = function () { form.setAttribute('data-confirmed', '1'); form.submit(); };
    import('/static/js/outbox.js')
      .then(function (m) { return m.unsentCount(form.getAttribute('data-outbox-user')); })
      .then(function (n) {
        if (n === 0 || window.confirm(n + (n === 1 ? ' evaluation has' : ' evaluations have') +
            ' not reached the server yet. They stay in this browser and are sent when you sign in here again. Sign out anyway?')) { go(); }
      }, go);
  }, true);
  document.addEventListener('DOMContentLoaded', function () {
    localise(document);
    // Tells an evaluation page in another tab that this browser is signed in (again): one whose
    // sign-in ended sends its outbox then (the storage event reaches the other tabs only).
    var who = document.querySelector('form[data-outbox-user]');
    if (who) {
      try { localStorage.setItem('bioglove-signed-in', who.getAttribute('data-outbox-user') + ' ' + Date.now()); } catch (e) { /* storage off */ }
    }
    // Report pages: "Print or save as PDF".
    document.querySelectorAll('[data-print]').forEach(function (b) {
      b.addEventListener('click', function () { window.print(); });
    });
  });
  document.addEventListener('htmx:afterSettle', function (e) { localise(e.target); });
})();
