// A real Foxglove WebSocket client (@foxglove/ws-protocol) for the tests of `pursuit view`.
//
// node foxglove_client.mjs URL SECONDS
//
// Connects with the subprotocol of the foxglove-sdk server, records every advertised channel,
// subscribes to the scene, state and events channels and to the first robot status channel,
// decodes every message as JSON for SECONDS s, validates each scene against Foxglove's own
// JSON Schema of foxglove.SceneUpdate (@foxglove/schemas) and every other message against the
// schema its channel advertised, then prints one JSON summary on stdout and exits 0 (1 when the
// connection fails).
import wsProtocol from "@foxglove/ws-protocol";
import schemas from "@foxglove/schemas/jsonschema.js";
import Ajv from "ajv";
import Ajv2020 from "ajv/dist/2020.js";
import WebSocket from "ws";

const [url, secondsText] = process.argv.slice(2);
const seconds = Number(secondsText || "3");
const { FoxgloveClient } = wsProtocol;
const SUBPROTOCOL = "foxglove.sdk.v1";

const foxgloveAjv = new Ajv({ strict: false, allErrors: false });
const validateScene = foxgloveAjv.compile(schemas.SceneUpdate);
const ownAjv = new Ajv2020({ strict: false });

const summary = {
  url, subprotocol: null, serverInfo: null, channels: [], topics: {}, invalid: {}, samples: {},
  decodeErrors: 0, errors: [],
};
const byId = new Map();
const validators = new Map();
const subscribed = new Map();
let started = 0;

const ws = new WebSocket(url, [SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const decoder = new TextDecoder();

function subscribe(channel) {
  if ([...subscribed.values()].includes(channel.id)) return;
  subscribed.set(client.subscribe(channel.id), channel.id);
}

client.on("open", () => { summary.subprotocol = ws.protocol; started = Date.now(); });
client.on("error", (e) => summary.errors.push(String(e && e.message ? e.message : e)));
client.on("serverInfo", (info) => { summary.serverInfo = { name: info.name, capabilities: info.capabilities }; });
client.on("advertise", (channels) => {
  for (const c of channels) {
    byId.set(c.id, c);
    summary.channels.push({ topic: c.topic, encoding: c.encoding, schemaName: c.schemaName,
                            schemaEncoding: c.schemaEncoding, schemaBytes: c.schema.length });
    if (c.topic.endsWith("/scene")) {
      validators.set(c.id, validateScene);
    } else {
      try { validators.set(c.id, ownAjv.compile(JSON.parse(c.schema))); }
      catch (e) { summary.errors.push(`schema of ${c.topic}: ${e.message}`); }
    }
    const firstStatus = c.topic.endsWith("/status") &&
      ![...subscribed.values()].some((id) => byId.get(id).topic.endsWith("/status"));
    if (/\/(scene|state|events|map)$/.test(c.topic) || firstStatus) subscribe(c);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const channel = byId.get(subscribed.get(subscriptionId));
  if (!channel) return;
  const t = summary.topics[channel.topic] || (summary.topics[channel.topic] =
    { count: 0, bytes: 0, firstMs: null, lastMs: null });
  const now = Date.now() - started;
  t.count += 1; t.bytes += data.byteLength; t.firstMs ??= now; t.lastMs = now;
  let message;
  try { message = JSON.parse(decoder.decode(data)); } catch (e) { summary.decodeErrors += 1; return; }
  const validate = validators.get(channel.id);
  if (validate && !validate(message)) {
    const list = summary.invalid[channel.topic] || (summary.invalid[channel.topic] = []);
    if (list.length < 5) list.push(foxgloveAjv.errorsText(validate.errors) || ownAjv.errorsText(validate.errors));
  }
  if (!(channel.topic in summary.samples)) summary.samples[channel.topic] = message;
  else if (channel.topic.endsWith("/scene")) summary.lastScene = message;
});

const timer = setTimeout(finish, (seconds + 10) * 1000);
ws.on("open", () => { clearTimeout(timer); setTimeout(finish, seconds * 1000); });
ws.on("error", (e) => { summary.errors.push(String(e.message || e)); finish(1); });

function finish(code = 0) {
  for (const t of Object.values(summary.topics)) {
    const span = (t.lastMs - t.firstMs) / 1000;
    t.rate = t.count > 1 && span > 0 ? (t.count - 1) / span : 0;
  }
  process.stdout.write(JSON.stringify(summary) + "\n");
  try { client.close(); } catch (e) { /* already closed */ }
  process.exit(code === 1 || !summary.subprotocol ? 1 : 0);
}
