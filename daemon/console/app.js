// The operator's console: every action is a duet.v1 RPC through duetd's bridge
// (POST /api/duet.v1.Studio/<Method>, protobuf's JSON mapping); the role checks are the API's.

const $ = (id) => document.getElementById(id);
let token = sessionStorage.getItem('duet-token') ?? null;
let role = null;

class ApiError extends Error {
  constructor(status, code, message) { super(message); this.status = status; this.code = code; }
}

async function call(method, body = {}) {
  const headers = { 'Content-Type': 'application/json' };
  if (token) headers.Authorization = `Bearer ${token}`;
  const r = await fetch(`/api/duet.v1.Studio/${method}`, { method: 'POST', headers, body: JSON.stringify(body) });
  const j = await r.json();
  if (!r.ok) throw new ApiError(r.status, j.status, j.message);
  return j;
}

// Each command carries a request id, so a double click or a retry answers what the first did.
function requestId() { return `console-${crypto.randomUUID()}`; }

function show(error) { $('error').textContent = error ? `${error.code ?? ''} ${error.message}` : ''; }

async function command(method, body) {
  show(null);
  try { await call(method, body); } catch (e) { show(e); }
  refresh();
}

function stateName(s) { return (s ?? '').replace('TAKE_STATE_', '').toLowerCase(); }

function renderStatus(st) {
  role = st.callerRole || role;
  $('who').textContent = st.caller ? `${st.caller} (${st.callerRole})` : '';
  $('timecode').textContent = st.houseTimecode?.label ?? '--:--:--:--';
  $('lock').textContent = (st.lock ?? '').replace('LOCK_STATE_', '').toLowerCase();
  const take = st.currentTake;
  const state = take ? stateName(take.state) : 'idle';
  const badge = $('state');
  badge.textContent = state === 'recording' ? 'RECORDING' : state === 'armed' ? 'ARMED' : state.toUpperCase();
  badge.className = state;
  $('take').textContent = take ? `${take.id}  ${state}${take.start ? '  from ' + take.start.label : ''}` : 'no take armed';
  const d = st.disk;
  $('disk').textContent = d ? `disk: ${d.forecast ?? ''}` : '';
  const observer = role === 'observer';
  $('arm-next').disabled = observer || !!take;
  $('arm-slate').disabled = observer || !!take;
  $('start').disabled = observer || state !== 'armed';
  $('stop').disabled = observer || state !== 'recording';
  $('abort').disabled = observer || !(state === 'armed' || state === 'recording');
}

function renderReadiness(r) {
  const body = $('devices').tBodies[0];
  body.replaceChildren(...(r.devices ?? []).map((d) => {
    const tr = document.createElement('tr');
    for (const [text, cls] of [[d.deviceId, ''], [d.ready ? 'ready' : 'NOT READY', d.ready ? 'ready' : 'notready'], [d.reason ?? '', '']]) {
      const td = document.createElement('td');
      td.textContent = text;
      if (cls) td.className = cls;
      tr.append(td);
    }
    return tr;
  }));
}

function renderShots(list, next) {
  $('shots').replaceChildren(...(list.shots ?? []).map((s) => {
    const li = document.createElement('li');
    li.textContent = `${s.id}: ${s.relationship}, ${s.emotion}  (${s.captured ?? 0} captured, ${s.good ?? 0} good)`;
    if (s.id === next) li.className = 'next';
    return li;
  }));
}

function renderTakes(list) {
  const body = $('take-list').tBodies[0];
  body.replaceChildren(...(list.takes ?? []).slice(-50).reverse().map((t) => {
    const tr = document.createElement('tr');
    for (const text of [t.id, stateName(t.state), t.select ?? '', t.verify ?? '']) {
      const td = document.createElement('td');
      td.textContent = text;
      tr.append(td);
    }
    const td = document.createElement('td');
    for (const select of ['good', 'ng', 'hold']) {
      const b = document.createElement('button');
      b.textContent = select === 'ng' ? 'NG' : select[0].toUpperCase() + select.slice(1);
      b.setAttribute('aria-label', `Mark ${t.id} ${select}`);
      b.disabled = role === 'observer';
      b.addEventListener('click', () => command('MarkTake', { id: t.id, select }));
      td.append(b);
    }
    tr.append(td);
    return tr;
  }));
}

async function refresh() {
  try {
    const st = await call('GetStatus');
    renderStatus(st);
    renderReadiness(await call('GetReadiness'));
    const shots = await call('ListShots').catch(() => ({ shots: [] }));
    const next = await call('GetShot', { next: true }).then((s) => s.shot?.id).catch(() => null);
    renderShots(shots, next);
    renderTakes(await call('ListTakes', { pageSize: 500 }));
  } catch (e) {
    if (e.status === 401 || e.status === 403) return loggedOut(e.message);
    show(e);
  }
}

function loggedOut(message) {
  sessionStorage.removeItem('duet-token');
  for (const id of ['studio', 'record', 'takes']) $(id).hidden = true;
  $('login').hidden = false;
  $('login-error').textContent = message ?? '';
}

async function logIn(candidate) {
  token = candidate || null;
  try {
    await call('GetStatus');
  } catch (e) {
    token = null;
    return loggedOut(e.status === 401 ? `That token is not accepted: ${e.message}` : e.message);
  }
  // GetStatus says the token's role: an observer's page offers no command (the API refuses
  // them anyway, whatever a page sends).
  if (token) sessionStorage.setItem('duet-token', token);
  $('login').hidden = true;
  for (const id of ['studio', 'record', 'takes']) $(id).hidden = false;
  refresh();
}

$('login-form').addEventListener('submit', (ev) => { ev.preventDefault(); logIn($('token').value.trim()); });
$('arm-next').addEventListener('click', () => command('ArmTake', { nextShot: true, requestId: requestId() }));
$('arm-slate').addEventListener('click', () => command('ArmTake', { slate: $('slate').value, requestId: requestId() }));
$('start').addEventListener('click', () => command('StartTake', { requestId: requestId() }));
$('stop').addEventListener('click', () => {
  const after = parseFloat($('after').value);
  command('StopTake', after > 0 ? { afterSeconds: after, requestId: requestId() } : { now: true, requestId: requestId() });
});
$('abort').addEventListener('click', () => { if (confirm('Abort the take?')) command('AbortTake'); });
document.addEventListener('keydown', (ev) => {
  if (ev.target instanceof HTMLInputElement) return;
  if (ev.key === ' ' && !$('start').disabled) { ev.preventDefault(); $('start').click(); }
  if (ev.key === 's' && !$('stop').disabled) $('stop').click();
  if (ev.key === 'a' && !$('arm-next').disabled) $('arm-next').click();
});

setInterval(() => { if ($('login').hidden) call('GetStatus').then(renderStatus).catch(() => {}); }, 200);
setInterval(() => { if ($('login').hidden) refresh(); }, 2000);
logIn(token ?? '');
