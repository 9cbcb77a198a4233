# Two commands do all the set-up on a fresh machine (Python 3.11, cmake, g++):
#   make run    create the environment, build the workspace, run the main job
#   make test   create the same environment, run the whole test suite
SHELL := /bin/bash
OUT ?= out

.PHONY: all env build run test bench clean
all: run

env build:
	@scripts/bootstrap.sh

run: build
	@source setup.bash && gmrt run --out $(OUT)

test: build
	@source setup.bash && python -m pytest -q

bench: build
	@source setup.bash && gmrt bench sim && gmrt bench graph

clean:
	rm -rf build install log $(OUT)
