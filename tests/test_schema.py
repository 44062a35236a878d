"""The committed JSON Schema files are those the message structs generate, and real messages
(every type, from a dynamic episode through the bus) validate against them."""

import json

import jsonschema
import pytest

from firefight_msgs_json import MESSAGE_TYPES, encode
from firefight.schemas import EXAMPLES, HERE, file_name, main
from firefight.runtime.env import HierarchicalEnv
from firefight.runtime.runner import random_masked
from sim_node.scenario import load_scenario
from simkit import run_steps


def test_the_committed_schema_files_are_current():
    assert main(["--check"]) == 0


@pytest.fixture(scope="module")
def messages():
    env = HierarchicalEnv(load_scenario("dynamic-high"))
    seen = {}
    for level, _ in run_steps(env, random_masked(env.caps), 1, 200):
        if level == "cca" and env.t > 0:  # the step before, complete
            for m in env.finished_log.messages:
                seen.setdefault(type(m), []).append(m)
    seen[type(env.host.layout)] = [env.host.layout]
    assert set(seen) == set(MESSAGE_TYPES)  # events included: every type occurs
    return seen


@pytest.mark.parametrize("kind", MESSAGE_TYPES, ids=lambda k: k.__name__)
def test_real_messages_validate_and_bad_ones_do_not(kind, messages):
    schema = json.loads((HERE / file_name(kind)).read_text())
    validator = jsonschema.Draft202012Validator(schema)
    for m in messages[kind][:50]:
        validator.validate(json.loads(encode(m)))
    bad = json.loads(encode(messages[kind][0]))
    bad["step"] = -1
    with pytest.raises(jsonschema.ValidationError):
        validator.validate(bad)
    bad = json.loads(encode(messages[kind][0]))
    bad["schema"] = "firefight/other"
    with pytest.raises(jsonschema.ValidationError):
        validator.validate(bad)


@pytest.mark.parametrize("kind", MESSAGE_TYPES, ids=lambda k: k.__name__)
def test_the_committed_examples_validate_and_decode(kind):
    """schema/examples/ (docs/interfaces.md shows them): real messages, valid for their schema."""
    from firefight_msgs_json import decode
    name = kind.SCHEMA.split("/")[-1]
    example = json.loads((EXAMPLES / f"{name}.json").read_text())
    jsonschema.Draft202012Validator(json.loads((HERE / file_name(kind)).read_text())).validate(example)
    assert json.loads(encode(decode(json.dumps(example), kind))) == example
