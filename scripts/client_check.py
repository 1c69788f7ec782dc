"""Calls every operation of the service once through a client generated from its OpenAPI
document by openapi-python-client, and fails on the first answer that is not the one expected.
Run by scripts/client.sh, which generates the client and starts the server."""

import io
import sys
import time

from rotordiag_client import Client
from rotordiag_client.api.diagnoses import create_diagnosis
from rotordiag_client.api.health import healthz, metrics, readyz
from rotordiag_client.api.jobs import cancel_job, delete_job, get_job, get_plot, list_jobs
from rotordiag_client.api.presets import get_preset, list_presets
from rotordiag_client.api.simulations import submit_cascade, submit_simulation
from rotordiag_client.models import (
    CascadeJobRequestPreset,
    Channel,
    DiagnosisJsonRequest,
    DiagnosisUpload,
    Direction,
    JobState,
    PresetName,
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
print("every operation answered through the generated client")
