#!/usr/bin/env node
// Reads a ditchsim run log with the TypeScript MCAP reader (@mcap/core) and decodes every message
// with protobufjs from the schema embedded in the file (@mcap/support), the way Foxglove does:
// nothing of ditchsim's own code is involved. Prints one JSON object to stdout:
//   {channels: {topic: {...summary}}, problems: [...]}
// and exits 1 when there are problems (what a Foxglove user would trip over), 2 when the file
// cannot be read at all.
//
//   node tests/js/check_log.js out/<run>/run.mcap
"use strict";

const fs = require("node:fs/promises");
const { McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers, protobufFromBinaryDescriptor } = require("@mcap/support");

// the particle frame's fields, in order (services/cosim/sph.py POINT_FIELDS)
const POINT_FIELDS = ["x", "y", "z", "pressure", "speed"];
const FLOAT32 = 7; // foxglove.PackedElementField.NumericType

function fileReadable(handle) {
  return {
    size: async () => BigInt((await handle.stat()).size),
    read: async (offset, size) => {
      const buf = new Uint8Array(Number(size));
      const { bytesRead } = await handle.read(buf, 0, buf.length, Number(offset));
      if (bytesRead !== buf.length) {
        throw new Error(`short read at ${offset}: ${bytesRead} of ${size} bytes`);
      }
      return buf;
    },
  };
}

// google.protobuf.Timestamp (protobufjs: seconds may be a Long) -> ns as BigInt
function stampNs(ts) {
  if (ts == null) return 0n;
  return BigInt(String(ts.seconds ?? 0)) * 1000000000n + BigInt(ts.nanos ?? 0);
}

function simNs(t) {
  return BigInt(Math.round(t * 1e9));
}

function near(a, b, tol = 1n) {
  const d = a - b;
  return d <= tol && d >= -tol;
}

async function main(path) {
  const handle = await fs.open(path, "r");
  const reader = await McapIndexedReader.Initialize({
    readable: fileReadable(handle),
    decompressHandlers: await loadDecompressHandlers(),
  });
  const problems = [];
  const types = new Map(); // schema id -> protobufjs Type
  const channels = {};
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    const c = (channels[ch.topic] = {
      schema: schema ? schema.name : null,
      schemaEncoding: schema ? schema.encoding : null,
      messageEncoding: ch.messageEncoding,
      count: 0,
      sequences: [],
      logTimes: [],
      steps: [],      // the message's own step field, where it has one
      stamps: [],     // ns: sim_time or the Foxglove timestamp
      decodeErrors: 0,
    });
    if (!schema) {
      problems.push(`${ch.topic}: no schema`);
      continue;
    }
    if (schema.encoding !== "protobuf" || ch.messageEncoding !== "protobuf") {
      problems.push(`${ch.topic}: schema encoding ${schema.encoding}, message encoding ${ch.messageEncoding}`);
      continue;
    }
    try {
      types.set(id, protobufFromBinaryDescriptor(schema.data).lookupType(schema.name));
    } catch (e) {
      problems.push(`${ch.topic}: schema ${schema.name} does not load in protobufjs: ${e.message}`);
    }
  }

  const decoded = {}; // topic -> first and last decoded message (for the checks below)
  for await (const m of reader.readMessages()) {
    const ch = reader.channelsById.get(m.channelId);
    const c = channels[ch.topic];
    c.count += 1;
    c.sequences.push(m.sequence);
    c.logTimes.push(m.logTime);
    const type = types.get(m.channelId);
    if (!type) continue;
    let msg;
    try {
      msg = type.decode(m.data);
    } catch (e) {
      c.decodeErrors += 1;
      continue;
    }
    if ("step" in type.fields) c.steps.push(Number(String(msg.step)));
    if ("sim_time" in type.fields) c.stamps.push(simNs(msg.sim_time));
    else if ("timestamp" in type.fields) c.stamps.push(stampNs(msg.timestamp));
    const d = (decoded[ch.topic] ??= { first: msg, last: msg, all: [] });
    d.last = msg;
    if (c.schema === "foxglove.SceneUpdate" || c.schema === "foxglove.PointCloud") d.all.push(msg);
  }
  await handle.close();

  const byEnd = (suffix) => Object.keys(channels).find((t) => t.endsWith(suffix));
  const stateTopic = byEnd("/body/state");
  // step -> sim time [ns] of the body state: what a step-less message's sequence must match
  const stepTime = new Map();
  if (stateTopic) {
    const s = channels[stateTopic];
    s.steps.forEach((k, i) => stepTime.set(k, s.stamps[i]));
  }
  const epoch = stateTopic ? channels[stateTopic].logTimes[0] - channels[stateTopic].stamps[0] : null;

  for (const [topic, c] of Object.entries(channels)) {
    if (c.decodeErrors) problems.push(`${topic}: ${c.decodeErrors} message(s) do not decode`);
    if (c.steps.length === c.count && c.count > 0) {
      // a step field: the MCAP sequence is that step
      const bad = c.steps.findIndex((k, i) => k !== c.sequences[i]);
      if (bad >= 0) problems.push(`${topic}: sequence ${c.sequences[bad]} != step ${c.steps[bad]} (message ${bad})`);
    }
    if (epoch !== null && c.stamps.length === c.count && c.count > 0) {
      const bad = c.stamps.findIndex((t, i) => !near(c.logTimes[i] - epoch, t));
      if (bad >= 0) {
        problems.push(`${topic}: log_time - epoch ${c.logTimes[bad] - epoch} != sim time ${c.stamps[bad]} ns (message ${bad})`);
      }
    }
  }

  // the step-less Foxglove channels: sequence = the step whose body state has their time
  for (const suffix of ["/sph/particles", "/body/frame"]) {
    const topic = byEnd(suffix);
    if (!topic) {
      problems.push(`no ${suffix} channel`);
      continue;
    }
    const c = channels[topic];
    c.sequences.forEach((k, i) => {
      if (i > 0 && k < c.sequences[i - 1]) problems.push(`${topic}: sequence decreases at message ${i}`);
      if (i > 0 && k <= 0) problems.push(`${topic}: sequence ${k} at message ${i}`);
      if (stateTopic && stepTime.has(k) && !near(stepTime.get(k), c.stamps[i])) {
        problems.push(`${topic}: message ${i} (t = ${c.stamps[i]} ns) has sequence ${k}, the step of t = ${stepTime.get(k)} ns`);
      } else if (stateTopic && !stepTime.has(k)) {
        problems.push(`${topic}: sequence ${k} is no recorded step`);
      }
    });
  }

  const pcTopic = byEnd("/sph/particles");
  if (pcTopic && decoded[pcTopic]) {
    const pc = decoded[pcTopic].first;
    const fields = pc.fields.map((f) => ({ name: f.name, offset: f.offset, type: f.type }));
    channels[pcTopic].pointStride = pc.point_stride;
    channels[pcTopic].fields = fields;
    channels[pcTopic].frameId = pc.frame_id;
    POINT_FIELDS.forEach((name, i) => {
      const f = fields.find((g) => g.name === name);
      if (!f || f.offset !== 4 * i || f.type !== FLOAT32) problems.push(`${pcTopic}: field ${name} is ${JSON.stringify(f)}`);
    });
    for (const msg of decoded[pcTopic].all) {
      if (msg.data.length % msg.point_stride !== 0) problems.push(`${pcTopic}: data is not whole points`);
    }
    // what Foxglove colours by: the last frame's pressure and speed ranges
    const last = decoded[pcTopic].last;
    const view = new DataView(last.data.buffer, last.data.byteOffset, last.data.byteLength);
    const n = last.data.length / last.point_stride;
    const range = (off) => {
      let lo = Infinity, hi = -Infinity;
      for (let i = 0; i < n; i++) {
        const v = view.getFloat32(i * last.point_stride + off, true);
        lo = Math.min(lo, v);
        hi = Math.max(hi, v);
      }
      return [lo, hi];
    };
    channels[pcTopic].points = n;
    channels[pcTopic].pressureRange = range(12);
    channels[pcTopic].speedRange = range(16);
  }

  const sceneTopic = byEnd("/body/scene");
  if (!sceneTopic) {
    problems.push("no /body/scene channel");
  } else {
    const c = channels[sceneTopic];
    if (c.schema !== "foxglove.SceneUpdate") problems.push(`${sceneTopic}: schema ${c.schema}`);
    if (c.count !== 1) problems.push(`${sceneTopic}: ${c.count} messages, not one`);
    const entities = (decoded[sceneTopic]?.first.entities ?? []).map((e) => ({
      id: e.id,
      frameId: e.frame_id,
      frameLocked: e.frame_locked,
      cubes: e.cubes.length,
      spheres: e.spheres.length,
      cylinders: e.cylinders.length,
      triangles: e.triangles.map((t) => ({ points: t.points.length, indices: t.indices.length })),
      metadata: Object.fromEntries(e.metadata.map((kv) => [kv.key, kv.value])),
    }));
    c.entities = entities;
    if (entities.length !== 1) problems.push(`${sceneTopic}: ${entities.length} entities`);
    for (const e of entities) {
      if (e.frameId !== "body" || !e.frameLocked) problems.push(`${sceneTopic}: entity ${e.id} in frame ${e.frameId}, frame_locked ${e.frameLocked}`);
      if (e.cubes + e.spheres + e.cylinders + e.triangles.length === 0) problems.push(`${sceneTopic}: entity ${e.id} draws nothing`);
    }
  }
  const frameTopic = byEnd("/body/frame");
  if (frameTopic && decoded[frameTopic]) {
    const f = decoded[frameTopic].first;
    channels[frameTopic].frames = [f.parent_frame_id, f.child_frame_id];
    if (f.parent_frame_id !== "world" || f.child_frame_id !== "body") problems.push(`${frameTopic}: ${f.parent_frame_id} -> ${f.child_frame_id}`);
  }

  // BigInt is not JSON: log times as strings, stamps dropped (they are in logTimes)
  for (const c of Object.values(channels)) {
    c.logTimes = c.logTimes.map(String);
    delete c.stamps;
  }
  process.stdout.write(JSON.stringify({ channels, problems }) + "\n");
  return problems.length ? 1 : 0;
}

if (process.argv.length !== 3) {
  process.stderr.write("usage: node check_log.js <run.mcap>\n");
  process.exit(2);
}
main(process.argv[2]).then(
  (code) => process.exit(code),
  (e) => {
    process.stderr.write(`check_log: ${e.stack || e}\n`);
    process.exit(2);
  },
);
