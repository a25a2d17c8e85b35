# formation_planner_ros developer targets.
#   make venv   .venv with the ROS 2 Jazzy wheels, the dependencies and the package
#   make test   the whole test suite (real rclpy over DDS restricted to localhost)
#   make demo   paper scenario 1 live over ROS 2 (filled in with the ROS nodes)

PYTHON ?= python3
VENV := .venv
VENV_PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# Every ROS process started from here talks to this machine only.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv test demo lint clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	test -x $(VENV_PY) || $(PYTHON) -m venv $(VENV)
	$(VENV_PY) -m pip install --quiet --upgrade pip
	$(VENV_PY) -m pip install --quiet -r requirements.txt
	$(VENV_PY) -m pip install --quiet -e .
	touch $(STAMP)

test: venv
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(VENV_PY) -m pytest test -q

lint: venv
	$(VENV_PY) -m pytest test/test_flake8.py test/test_pep257.py -q

# Placeholder: the ROS engineer fills this in (replanner, mock_formation and
# threat_publisher as separate processes on paper scenario 1, then a picture).
demo: venv
	$(VENV)/bin/formation-planner plan config/scenarios/paper_scenario1.yaml \
		--out out/paper_scenario1_plan.json --plot out/paper_scenario1.png

clean:
	rm -rf build install log out .pytest_cache
