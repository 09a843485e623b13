"""The log room: MCAP logs of pursuit runs, written and read with the `mcap` package.

- `profile`: the pursuit profile (channels, `jsonschema` schemas, log and publish times).
- `writer`: `LogWriter` (chunks closed by age, for a bounded loss window), `SplitLogWriter`.
- `reader`: `LogReader` over `RecordScan`, the sequential pass that also reads cut files.
- `recovery`: `recover`, a damaged or unfinalized log copied into a finalized one.
- `scene`: the Foxglove scene channel of a world.
- `errors`: `LogError`, `NotALog`.
- `command`: `pursuit log info | recover | verify`.
"""
