"""Calls every operation of the service once through a client generated from its OpenAPI
document by openapi-python-client, and fails on the first answer that is not the one expected.
Run by scripts/client.sh, which generates the client and starts the server."""

import io
import math
import sys
import time

from rotordiag_client import Client
from rotordiag_client.api.diagnoses import create_diagnosis
from rotordiag_client.api.health import healthz, metrics, readyz
from rotordiag_client.api.jobs import cancel_job, delete_job, get_job, get_plot, list_jobs
from rotordiag_client.api.machines import (
    create_machine, create_measurement, delete_machine, get_fleet_health, get_machine,
    get_machine_health, get_measurement, list_machines, list_measurements, mark_reference,
    measurement_plot, patch_machine, rediagnose_measurement, unmark_reference)
from rotordiag_client.api.presets import get_preset, list_presets
from rotordiag_client.api.simulations import submit_cascade, submit_simulation
from rotordiag_client.models import (
    CascadeJobRequestPreset,
    Channel,
    DiagnosisJsonRequest,
    DiagnosisUpload,
    Direction,
    JobState,
    MachinePatch,
    MachineSpecPreset,
    MeasurementRequest,
    MeasurementUpload,
    PresetName,
    ReferenceRequest,
    SimulationJobRequestPreset,
    SimulationJobRequestPresetSpeedsRpm,
    SimulationJobRequestSystem,
    SimulationJobRequestSystemSpeedsRpm,
    SpeedSweepRange,
    SpeedSweepRangeRange,
)
from rotordiag_client.types import File

client = Client(base_url=sys.argv[1], timeout=60.0)
CHANNEL_7Y = Channel(node=7, direction=Direction.Y)


def expect(name, response, status):
    if response.status_code != status:
        sys.exit(f"{name}: answered {response.status_code}, expected {status}: {response.content[:300]!r}")
    print(f"{name}: {status}")
    return response.parsed


def speeds(kind, lp, hp):
    value = kind()
    value["lp"], value["hp"] = lp, hp
    return value


for operation in (healthz, readyz, metrics):
    expect(operation.__name__.split(".")[-1], operation.sync_detailed(client=client), 200)
expect("list_presets", list_presets.sync_detailed(client=client), 200)
system = expect("get_preset", get_preset.sync_detailed("dual-rotor-rig", client=client), 200)

preset_job = SimulationJobRequestPreset(
    preset=PresetName.DUAL_ROTOR_RIG,
    speeds_rpm=speeds(SimulationJobRequestPresetSpeedsRpm, 2000, 3160),
    transient_time=0.5, record_time=1.0, channels=[CHANNEL_7Y], include_waveforms=True)
job = expect("submit_simulation (preset)", submit_simulation.sync_detailed(client=client, body=preset_job, wait=30), 200)
assert job.state == JobState.SUCCEEDED, job
# The system the preset endpoint gave back, sent as a system.
system_job = SimulationJobRequestSystem(
    system=system, speeds_rpm=speeds(SimulationJobRequestSystemSpeedsRpm, 2000, 3160),
    transient_time=0.2, record_time=0.5, channels=[CHANNEL_7Y])
expect("submit_simulation (system)", submit_simulation.sync_detailed(client=client, body=system_job, wait=30), 200)

sweep = SpeedSweepRange(range_=SpeedSweepRangeRange(lp_rpm_start=1800, lp_rpm_stop=2200, steps=3, speed_ratio=1.58))
cascade = CascadeJobRequestPreset(preset=PresetName.DUAL_ROTOR_RIG, speeds=sweep,
                                  transient_time=0.3, record_time=0.5, channels=[CHANNEL_7Y])
cascaded = expect("submit_cascade", submit_cascade.sync_detailed(client=client, body=cascade, wait=30), 200)
assert cascaded.state == JobState.SUCCEEDED and len(cascaded.result.points) == 3, cascaded

page = expect("list_jobs", list_jobs.sync_detailed(client=client, limit=5), 200)
assert page.total == 3, page
expect("get_job", get_job.sync_detailed(job.id, client=client), 200)
plot = get_plot.sync_detailed(cascaded.id, "cascade.svg", client=client)
expect("get_plot", plot, 200)
assert plot.content.startswith(b"<svg"), plot.content[:80]

long_job = SimulationJobRequestPreset(preset=PresetName.DUAL_ROTOR_RIG,
                                      speeds_rpm=speeds(SimulationJobRequestPresetSpeedsRpm, 2000, 3160),
                                      transient_time=4.0, record_time=1.0)
queued = expect("submit_simulation (long)", submit_simulation.sync_detailed(client=client, body=long_job), 202)
expect("cancel_job", cancel_job.sync_detailed(queued.id, client=client), 202)
expect("delete_job", delete_job.sync_detailed(queued.id, client=client), 204)
expect("get_job (deleted)", get_job.sync_detailed(queued.id, client=client), 404)

samples = [1e-6 * ((k * 7919) % 13 - 6) for k in range(2000)]
diagnosis = DiagnosisJsonRequest(samples=samples, sample_rate_hz=1000.0, n1_rpm=2000.0, n2_rpm=3160.0)
report = expect("create_diagnosis (JSON)", create_diagnosis.sync_detailed(client=client, body=diagnosis), 200)
assert report.verdict is not None
csv = "\n".join(str(s) for s in samples).encode()
upload = DiagnosisUpload(file=File(payload=io.BytesIO(csv), file_name="signal.csv"), sample_rate_hz=1000.0)
expect("create_diagnosis (upload)", create_diagnosis.sync_detailed(client=client, body=upload), 200)

# A machine's life: created, changed, measured (JSON and upload), marked, health, deleted.
machine_spec = MachineSpecPreset.from_dict({
    "name": "client-rig", "preset": "dual-rotor-rig",
    "sensors": [{"name": "7y", "node": 7, "direction": "y", "sample_rate_hz": 2000.0}],
    "tags": {"site": "lab"}})
machine = expect("create_machine", create_machine.sync_detailed(client=client, body=machine_spec), 201)
expect("list_machines", list_machines.sync_detailed(client=client), 200)
expect("get_machine", get_machine.sync_detailed(machine.id, client=client), 200)
patch = MachinePatch.from_dict({"tags": {"site": "lab", "serial": "1207"}})
changed = expect("patch_machine", patch_machine.sync_detailed(machine.id, client=client, body=patch), 200)
assert changed.tags["serial"] == "1207", changed

# Two seconds of N1, N2 and two mixed lines at 2000 / 3160 rpm, 2 kHz.
n1, n2 = 2000 / 60, 3160 / 60
lines = [(n1, 20e-6), (n2, 15e-6), (n2 - n1, 1e-6), (2 * n1 - n2, 0.5e-6)]
record = [sum(a * math.cos(2 * math.pi * f * k / 2000) for f, a in lines) for k in range(4000)]
body = MeasurementRequest(sensor="7y", samples=record, n1_rpm=2000.0, n2_rpm=3160.0,
                          taken_at="2026-12-16T08:00:00Z")
measured = expect("create_measurement (JSON)",
                  create_measurement.sync_detailed(machine.id, client=client, body=body), 201)
assert measured.report.verdict is not None, measured
csv = "\n".join(str(s) for s in record).encode()
upload = MeasurementUpload(file=File(payload=io.BytesIO(csv), file_name="record.csv"), sensor="7y",
                           n1_rpm=2000.0, n2_rpm=3160.0)
expect("create_measurement (upload)", create_measurement.sync_detailed(machine.id, client=client, body=upload), 201)
page = expect("list_measurements", list_measurements.sync_detailed(machine.id, client=client, limit=10), 200)
assert len(page.measurements) == 2, page
expect("get_measurement", get_measurement.sync_detailed(machine.id, measured.id, client=client), 200)
drawn = measurement_plot.sync_detailed(machine.id, measured.id, client=client)
expect("measurement_plot", drawn, 200)
assert drawn.content.startswith(b"<svg"), drawn.content[:80]
expect("rediagnose_measurement", rediagnose_measurement.sync_detailed(machine.id, measured.id, client=client), 200)
mark = ReferenceRequest(reason="after overhaul", force=True)
marked = expect("mark_reference", mark_reference.sync_detailed(machine.id, measured.id, client=client, body=mark), 200)
assert marked.reference.reason == "after overhaul", marked
expect("unmark_reference", unmark_reference.sync_detailed(machine.id, measured.id, client=client), 200)
health = expect("get_machine_health", get_machine_health.sync_detailed(machine.id, client=client), 200)
assert len(health.sensors[0].trend) == 2, health
fleet = expect("get_fleet_health", get_fleet_health.sync_detailed(client=client), 200)
assert fleet.machines[0].name == "client-rig", fleet
expect("delete_machine", delete_machine.sync_detailed(machine.id, client=client), 204)
expect("get_machine (deleted)", get_machine.sync_detailed(machine.id, client=client), 404)
print("every operation answered through the generated client")
