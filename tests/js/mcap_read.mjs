// Reads an MCAP log with @mcap/core, the library Foxglove opens files with, and prints one JSON
// line: what its indexed reader (summary, statistics, message indexes; every CRC checked) and
// its stream reader (every record in file order, the data section's CRC checked) found.
//
//   node mcap_read.mjs FILE [TOPIC START_NS END_NS]
//
// With TOPIC, START_NS and END_NS the indexed reader also reads that topic between those log
// times (inclusive), as a panel that shows one channel over a time range does.
import { open, readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";

const [file, topic, start, end] = process.argv.slice(2);

function fail(message) {
  console.log(JSON.stringify({ error: String(message) }));
  process.exit(1);
}

async function main() {
  await zstd.isLoaded;
  const decompressHandlers = {
    zstd: (data, size) => zstd.decompress(data, Number(size)),
  };
  const handle = await open(file, "r");
  try {
    const readable = {
      size: async () => BigInt((await handle.stat()).size),
      read: async (offset, length) => {
        const buffer = new Uint8Array(Number(length));
        const { bytesRead } = await handle.read(buffer, 0, buffer.length, Number(offset));
        if (bytesRead !== buffer.length) throw new Error(`short read at ${offset}`);
        return buffer;
      },
    };
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    const decoder = new TextDecoder();
    const row = (m) => [
      reader.channelsById.get(m.channelId).topic,
      m.logTime.toString(),
      m.publishTime.toString(),
      m.sequence,
      decoder.decode(m.data),
    ];
    const messages = [];
    for await (const m of reader.readMessages()) messages.push(row(m));
    let range = null;
    if (topic !== undefined) {
      range = [];
      const query = { topics: [topic], startTime: BigInt(start), endTime: BigInt(end) };
      for await (const m of reader.readMessages(query)) range.push(row(m));
    }
    const stats = reader.statistics;
    const counts = {};
    for (const [id, n] of stats.channelMessageCounts) {
      counts[reader.channelsById.get(id).topic] = Number(n);
    }
    const schemas = {};
    for (const channel of reader.channelsById.values()) {
      schemas[channel.topic] = channel.schemaId ? reader.schemasById.get(channel.schemaId).name : "";
    }
    const metadata = [];
    for await (const m of reader.readMetadata()) metadata.push([m.name, Object.fromEntries(m.metadata)]);

    const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
    stream.append(await readFile(file));
    const records = {};
    const streamed = [];
    for (let record; (record = stream.nextRecord()); ) {
      records[record.type] = (records[record.type] ?? 0) + 1;
      if (record.type === "Message") streamed.push(row(record));
    }
    console.log(
      JSON.stringify({
        library: reader.header.library,
        message_count: Number(stats.messageCount),
        chunk_count: reader.chunkIndexes.length,
        channel_counts: counts,
        schemas,
        metadata,
        messages,
        range,
        stream_done: stream.done(),
        records,
        streamed,
      }),
    );
  } finally {
    await handle.close();
  }
}

main().catch(fail);
