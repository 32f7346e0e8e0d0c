"""Read MCAP files with the Python `mcap` package's default reader.

    python3 read_log.py FILE...

For each file, one JSON line on standard output: {"file": FILE, "messages":
[[topic, sequence, log_time, data], ...]} with every message that
`make_reader(f).iter_messages()` yields (data as text), or {"file": FILE,
"error": "..."} if it raised. The vine-host tests compare this with what the
recorder wrote.
"""

import json
import sys

from mcap.reader import make_reader


def read(path):
    messages = []
    try:
        with open(path, "rb") as f:
            for _schema, channel, message in make_reader(f).iter_messages():
                data = message.data.decode("utf-8", errors="replace")
                messages.append([channel.topic, message.sequence, message.log_time, data])
    except Exception as e:  # any failure is the answer for this file
        return {"file": path, "error": f"{type(e).__name__}: {e}", "before": len(messages)}
    return {"file": path, "messages": messages}


def main():
    for path in sys.argv[1:]:
        print(json.dumps(read(path)))


if __name__ == "__main__":
    main()
