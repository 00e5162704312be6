# Reversing allowed (Reeds-Shepp): the only scenario with cusps. A passive
# chain is unstable in reverse, so the tractor-only baseline jack-knifes here
# and plan() has to repair (or fall back to driving forward).
name: warehouse-auriga-reverse
description: "Auriga-alpha-like robot with 2 carts, reversing allowed"
map: warehouse
vehicle: auriga-alpha-like
queries: bundled
request: {allow_reverse: true}
quick: {planners: [bitstar, rrtconnect], seeds: 3, time_limit: 2.0, queries: [0, 1]}
full: {planners: all, seeds: 10, time_limit: 5.0}
