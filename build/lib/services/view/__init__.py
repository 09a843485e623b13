"""`pursuit view`: watch a run live, in Foxglove or in a browser.

One process, a zenoh client of one world that never publishes on zenoh:
- `live.py`: what the viewers see (map, newest state and statuses, trails, captures, rates),
  fed from zenoh callbacks, with no zenoh in it;
- `page_frames.py`: the JSON messages the built-in page draws from;
- `foxglove_bridge.py`: the Foxglove WebSocket server and its channels;
- `web.py`: the HTTP server of the page and its WebSocket, one newest frame per viewer;
- `static/`: the page itself (plain HTML and JavaScript, no build step);
- `intake.py`: the zenoh subscriptions, drained by one thread;
- `server.py`: the process, putting these together; `command.py`: the command line;
- `options.py`: the flags that `pursuit up` and `pursuit replay` share to start a viewer.
"""
