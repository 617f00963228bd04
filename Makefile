.PHONY: setup check lint test bench
setup:            ## install demo-rl with the development extras
	python -m pip install -e ".[dev]"
lint:             ## ruff + mypy
	ruff check . && ruff format --check . && mypy
test:             ## the test suite (fast; slow tests: pytest -m slow)
	python -m pytest
check: lint test
bench:            ## speed benchmarks
	demo-rl bench env && demo-rl bench train
