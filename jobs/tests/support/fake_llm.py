"""A small server that speaks OpenAI's chat-completions endpoint, for the `llm` interpreter's
tests: it logs every request (one JSON line each) and answers with the assistant turn of the
first in-context example, fenced as chat models like to, or with a malformed answer when the
prompt asks for one.

It binds a free port itself and prints it as its first line: a port picked by the test and
released before this process bound it could be taken meanwhile (by another test's server)."""
import json
import sys
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

log_path = sys.argv[1]


class Handler(BaseHTTPRequestHandler):
    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        with open(log_path, "a") as log:
            log.write(json.dumps({"path": self.path, "auth": self.headers.get("Authorization"), "body": body}) + "\n")
        if self.path != "/v1/chat/completions":
            return self.reply(404, {"error": {"message": "no such endpoint"}})
        prompt = body["messages"][-1]["content"]
        examples = [m["content"] for m in body["messages"] if m["role"] == "assistant"]
        content = "Summary: nonsense\nExplanation: x\nActor Vector:\n- 'V1': [1, 2]\n" if "MALFORMED" in prompt \
            else "```\n" + examples[0] + "\n```"
        self.reply(200, {"choices": [{"index": 0, "message": {"role": "assistant", "content": content}}]})

    def reply(self, status, payload):
        data = json.dumps(payload).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, *args):
        pass


server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
print(server.server_address[1], flush=True)
server.serve_forever()
