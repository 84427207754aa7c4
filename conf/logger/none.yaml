# No external logger: metrics.jsonl and the console only.
name: none
