"""A Python client generated from openapi.yaml, used as a new user would.

Run by .ci/pyclient.sh against a live mdle-server: every example mission
(examples/*.json) is read into the generated `Mission` model, submitted with
`wait=true`, and must come back as a typed `MissionResult` that has
succeeded; the stored mission read back through `get_mission` must carry
the same performance; the bank listed and one entry read as typed models,
its notation as text. Exits non-zero on the first mismatch.
"""
import glob
import json
import sys

sys.path.insert(0, sys.argv[2])
from md_le_behavior_bank_client import AuthenticatedClient  # noqa: E402
from md_le_behavior_bank_client.api.default import (  # noqa: E402
    get_bank_entry,
    get_bank_entry_notation,
    get_mission,
    list_bank,
    submit_mission,
)
from md_le_behavior_bank_client.models import (  # noqa: E402
    BankEntry,
    BankEntryPage,
    Mission,
    MissionResult,
)


def check(cond, what):
    if not cond:
        print(f"FAIL: {what}")
        sys.exit(1)


base, examples, token = sys.argv[1], sys.argv[3], sys.argv[4]
client = AuthenticatedClient(base_url=base, token=token, timeout=600)
ran = 0
for path in sorted(glob.glob(f"{examples}/*.json")):
    doc = json.load(open(path))
    result = submit_mission.sync(client=client, body=Mission.from_dict(doc), wait=True)
    check(isinstance(result, MissionResult), f"{path}: a MissionResult, got {result!r}")
    check(result.status.value == "succeeded", f"{path}: status {result.status}")
    again = get_mission.sync(client=client, id=result.id)
    check(isinstance(again, MissionResult), f"{path}: get_mission is a MissionResult")
    check(again.performance.theta == result.performance.theta, f"{path}: stored Θ")
    check(again.outcome == result.outcome, f"{path}: stored outcome")
    print(f"{path}: {result.outcome.value}, Θ = {result.performance.theta:.4f}")
    ran += 1
check(ran >= 6, f"every example ran ({ran})")

page = list_bank.sync(client=client)
check(isinstance(page, BankEntryPage), f"list_bank is a BankEntryPage, got {page!r}")
check(len(page.items) > 0, "the examples promoted bank entries")
entry = get_bank_entry.sync(client=client, id=page.items[0].id)
check(isinstance(entry, BankEntry), f"get_bank_entry is a BankEntry, got {entry!r}")
text = get_bank_entry_notation.sync(client=client, id=entry.id)
check(isinstance(text, str) and entry.name in text, f"the notation names the entry: {text!r}")
print(f"bank: {len(page.items)} entries listed; entry {entry.id} `{entry.name}` read typed and as notation")
