// Glove sources behind one interface. Each takes `events`:
//   onBytes(Uint8Array)   bytes from the glove, in order (any chunking: the decoder copes);
//   onNewConnection()     a (re)connection: the bytes that follow do not continue earlier ones;
//   onState(text, kind)   what to tell the clinician; kind is 'ok', 'warn', 'error' or 'info';
// and offers connect() (rejects with a message for people), write(bytes) and close().
// Bytes go to the WebAssembly module unchanged: the same decoder reads every source.

const CAL = new TextEncoder().encode('cal');

function withTimeout(promise, ms, message) {
  let timer;
  const timeout = new Promise((_, reject) => { timer = setTimeout(() => reject(new Error(message)), ms); });
  return Promise.race([promise, timeout]).finally(() => clearTimeout(timer));
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/** The glove over Web Bluetooth (the RN4871's transparent UART service). */
export class BluetoothSource {
  constructor(ids, events) {
    this.ids = ids;
    this.events = events;
    this.closed = false;
    this.tx = null;
    this.rx = null;
    this.onValue = (e) => {
      const v = e.target.value;
      this.events.onBytes(new Uint8Array(v.buffer, v.byteOffset, v.byteLength).slice());
    };
  }

  static available() { return !!(navigator.bluetooth && navigator.bluetooth.requestDevice); }

  async connect() {
    if (!BluetoothSource.available()) {
      throw new Error('This browser has no Web Bluetooth. Use Chrome or Edge on a computer (over https or on this computer), or connect the glove by serial cable or through the bridge.');
    }
    this.device = await navigator.bluetooth.requestDevice({ filters: [{ services: [this.ids.service] }] });
    this.device.addEventListener('gattserverdisconnected', () => this.dropped());
    this.events.onState('Connecting to ' + (this.device.name || 'the glove') + '…', 'info');
    await this.open();
  }

  async open() {
    const ms = this.ids.connect_timeout_s * 1000;
    const server = await withTimeout(this.device.gatt.connect(), ms,
      'The glove did not answer within ' + this.ids.connect_timeout_s + ' s: is it switched on and near?');
    const service = await withTimeout(server.getPrimaryService(this.ids.service), ms, 'The glove did not list its service in time.');
    if (this.tx) { this.tx.removeEventListener('characteristicvaluechanged', this.onValue); }
    this.tx = await service.getCharacteristic(this.ids.tx);
    this.rx = await service.getCharacteristic(this.ids.rx);
    this.tx.addEventListener('characteristicvaluechanged', this.onValue);
    this.events.onNewConnection();
    await this.tx.startNotifications();
    this.events.onState('Glove connected (Bluetooth).', 'ok');
  }

  /** The link dropped: reconnect until it works or the clinician disconnects. */
  async dropped() {
    if (this.closed || this.reconnecting) { return; }
    this.reconnecting = true;
    let wait = 250;
    while (!this.closed) {
      this.events.onState('Bluetooth connection lost: reconnecting…', 'warn');
      try {
        await this.open();
        break;
      } catch (e) {
        await sleep(wait);
        wait = Math.min(wait * 2, 2000);
      }
    }
    this.reconnecting = false;
  }

  async write(bytes) {
    if (!this.rx) { throw new Error('not connected'); }
    if (this.rx.writeValueWithoutResponse) { await this.rx.writeValueWithoutResponse(bytes); } else { await this.rx.writeValue(bytes); }
  }

  close() {
    this.closed = true;
    if (this.tx) { this.tx.removeEventListener('characteristicvaluechanged', this.onValue); }
    if (this.device && this.device.gatt && this.device.gatt.connected) { this.device.gatt.disconnect(); }
  }
}

/** A wired glove over Web Serial (Chrome and Edge on a computer). */
export class SerialSource {
  constructor(events) { this.events = events; this.closed = false; }

  static available() { return !!navigator.serial; }

  async connect() {
    if (!SerialSource.available()) {
      throw new Error('This browser has no Web Serial. Use Chrome or Edge on a computer, or run `bioglove bridge` and connect through the bridge.');
    }
    this.port = await navigator.serial.requestPort();
    await this.open();
    navigator.serial.addEventListener('connect', (e) => { if (e.target === this.port && !this.closed) { this.open().catch(() => {}); } });
  }

  async open() {
    await this.port.open({ baudRate: 115200 });
    this.events.onNewConnection();
    this.events.onState('Glove connected (serial).', 'ok');
    this.readLoop();
  }

  async readLoop() {
    while (!this.closed && this.port.readable) {
      this.reader = this.port.readable.getReader();
      try {
        for (;;) {
          const { value, done } = await this.reader.read();
          if (done) { break; }
          if (value) { this.events.onBytes(value); }
        }
      } catch (e) {
        // A read error (cable pulled): fall through and report.
      } finally {
        this.reader.releaseLock();
      }
    }
    if (!this.closed) { this.events.onState('Serial cable unplugged: plug it in again to go on.', 'warn'); }
  }

  async write(bytes) {
    const w = this.port.writable.getWriter();
    try { await w.write(bytes); } finally { w.releaseLock(); }
  }

  close() {
    this.closed = true;
    if (this.reader) { this.reader.cancel().catch(() => {}); }
    if (this.port) { this.port.close().catch(() => {}); }
  }
}

/** The serial bridge (`bioglove bridge`): binary messages carry the glove's bytes, text
 *  messages the port's status (see the bridge's module documentation). */
export class BridgeSource {
  constructor(url, events) { this.url = url; this.events = events; this.closed = false; }

  connect() {
    return new Promise((resolve, reject) => {
      let settled = false;
      const ws = new WebSocket(this.url);
      ws.binaryType = 'arraybuffer';
      this.ws = ws;
      ws.onopen = () => { settled = true; this.events.onNewConnection(); resolve(); };
      ws.onmessage = (m) => {
        if (typeof m.data !== 'string') { this.events.onBytes(new Uint8Array(m.data)); return; }
        let s;
        try { s = JSON.parse(m.data); } catch (e) { return; }
        this.status(s);
      };
      ws.onclose = () => {
        if (!settled) {
          settled = true;
          reject(new Error('No bridge at ' + this.url + ': start `bioglove bridge --port … --allow-origin ' + location.origin + '` on this computer.'));
          return;
        }
        if (!this.closed) {
          this.events.onState('Bridge connection lost: reconnecting…', 'warn');
          setTimeout(() => { if (!this.closed) { this.connect().catch(() => this.ws.onclose()); } }, 2000);
        }
      };
    });
  }

  status(s) {
    switch (s.status) {
      case 'connected': this.events.onState('Glove connected (bridge, ' + s.port + ').', 'ok'); break;
      case 'reconnected': this.events.onNewConnection(); this.events.onState('Glove connected again (bridge).', 'ok'); break;
      case 'disconnected': this.events.onState('Bridge: ' + (s.message || 'the port is not open') + '.', 'warn'); break;
      case 'not_a_glove': this.events.onState('Bridge: the device on ' + s.port + ' sends no glove frames (wrong port or speed?).', 'error'); break;
      case 'write_failed': this.events.onState('Bridge: ' + (s.message || 'writing to the glove failed') + '.', 'warn'); break;
      default: break; // stats, overrun and later kinds: nothing to tell.
    }
  }

  async write(bytes) { this.ws.send(bytes); }

  close() { this.closed = true; if (this.ws) { this.ws.close(); } }
}

/** The virtual glove: the simulator inside the WebAssembly module, stepped by the page's clock. */
export class VirtualSource {
  constructor(wasm, scenario, start, events) {
    this.wasm = wasm; this.scenario = scenario; this.start = start; this.events = events;
  }

  async connect() {
    const seed = (Math.random() * 0xffffffff) >>> 0;
    this.glove = new this.wasm.VirtualGlove(this.scenario, seed, this.start.limb, this.start.sensor_position);
    this.t0 = performance.now();
    this.events.onNewConnection();
    this.events.onState('Virtual glove running "' + this.scenario + '".', 'ok');
    this.timer = setInterval(() => {
      const bytes = this.glove.advance((performance.now() - this.t0) / 1000);
      if (bytes.length) { this.events.onBytes(bytes); }
    }, 15);
  }

  async write(bytes) { this.glove.write((performance.now() - this.t0) / 1000, bytes); }

  close() {
    clearInterval(this.timer);
    if (this.glove) { this.glove.free(); this.glove = null; }
  }
}

export { CAL };
