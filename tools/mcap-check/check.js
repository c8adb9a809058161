#!/usr/bin/env node
// Opens MCAP files with the reference reader (@mcap/core's indexed reader, which checks chunk
// CRCs after decompressing) and prints, per file, the messages per channel and the chunk codecs.
// Exit 1 when a file cannot be read or its message count disagrees with its statistics.
//
// Usage: node tools/mcap-check/check.js FILE.mcap...   (after `npm ci --prefix tools/mcap-check`)

"use strict";
const fs = require("fs");
const { McapIndexedReader } = require("@mcap/core");
const fzstd = require("fzstd");
const lz4 = require("lz4js");

const decompressHandlers = {
  zstd: (data, size) => {
    const out = fzstd.decompress(data, new Uint8Array(Number(size)));
    return out;
  },
  lz4: (data, size) => {
    const out = new Uint8Array(Number(size));
    const n = lz4.decompressFrame(data, out);
    if (n !== Number(size)) throw new Error(`lz4 chunk gave ${n} bytes, expected ${size}`);
    return out;
  },
};

function fileReadable(path) {
  const fd = fs.openSync(path, "r");
  const size = BigInt(fs.fstatSync(fd).size);
  return {
    size: async () => size,
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      fs.readSync(fd, buf, 0, Number(length), Number(offset));
      return new Uint8Array(buf.buffer, buf.byteOffset, buf.byteLength);
    },
  };
}

async function check(path) {
  const reader = await McapIndexedReader.Initialize({ readable: fileReadable(path), decompressHandlers });
  const counts = new Map();
  for await (const msg of reader.readMessages({ validateCrcs: true })) {
    counts.set(msg.channelId, (counts.get(msg.channelId) ?? 0) + 1);
  }
  const codecs = new Set(reader.chunkIndexes.map((c) => c.compression || "none"));
  let total = 0;
  const parts = [];
  for (const [id, ch] of reader.channelsById) {
    const n = counts.get(id) ?? 0;
    total += n;
    parts.push(`${ch.topic} ${n}`);
  }
  const expected = reader.statistics ? Number(reader.statistics.messageCount) : total;
  if (expected !== total) throw new Error(`${total} messages read, statistics say ${expected}`);
  console.log(`${path}: ${parts.join(", ")} messages; chunks ${[...codecs].join("+")}`);
}

(async () => {
  let failed = 0;
  for (const path of process.argv.slice(2)) {
    try {
      await check(path);
    } catch (e) {
      console.log(`${path}: ${e.message}`);
      failed += 1;
    }
  }
  process.exit(failed ? 1 : 0);
})();
