# No external logger: metrics.jsonl and the console only.
defaults:
  - /schema/logger/logger@_here_
  - _self_
name: none
