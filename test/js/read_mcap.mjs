// Copyright 2026 xdrr_ros authors. Apache-2.0.
// Reads an MCAP file with Foxglove's packages and decodes every message from its ros2msg schema:
//   node read_mcap.mjs FILE.mcap   ->  one JSON line {profile, messages, decoded, topics: {topic: count}, first: {...}}
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { decompress as zstdDecompress } from "fzstd";

const file = await open(process.argv[2], "r");
const size = BigInt((await file.stat()).size);
const readable = {
  size: async () => size,
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await file.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, n) => zstdDecompress(data, new Uint8Array(Number(n))) },
});
const readers = new Map();
for (const [id, schema] of reader.schemasById) {
  readers.set(id, new MessageReader(parse(new TextDecoder().decode(schema.data), { ros2: true })));
}
const out = { profile: reader.header.profile, messages: 0, decoded: 0, topics: {}, first: {}, errors: [] };
for await (const msg of reader.readMessages()) {
  const channel = reader.channelsById.get(msg.channelId);
  out.messages += 1;
  out.topics[channel.topic] = (out.topics[channel.topic] ?? 0) + 1;
  try {
    const value = readers.get(channel.schemaId).readMessage(msg.data);
    out.decoded += 1;
    if (!(channel.topic in out.first)) {
      out.first[channel.topic] = { frame_id: value.header?.frame_id ?? null, stamp_sec: value.header?.stamp?.sec ?? null,
        length: value.poses?.length ?? value.patches?.length ?? value.registrations?.length ?? value.vertebrae?.length ?? null };
    }
  } catch (e) {
    out.errors.push(`${channel.topic}: ${e}`);
  }
}
await file.close();
console.log(JSON.stringify(out));
