// Prints Foxglove's published JSON Schema of one message (default foxglove.SceneUpdate) from
// the @foxglove/schemas package, so that Python tests can validate against it.
import schemas from "@foxglove/schemas/jsonschema.js";

const name = process.argv[2] || "SceneUpdate";
if (!(name in schemas)) {
  process.stderr.write(`no schema ${name} in @foxglove/schemas\n`);
  process.exit(2);
}
process.stdout.write(JSON.stringify(schemas[name]) + "\n");
