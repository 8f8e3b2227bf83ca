"""The published outputs as models: what a researcher reads, field by field.

Every output a researcher reads has a pydantic model here, and its JSON Schema is generated
from the model (`json_schema(kind)`, `hdca schema KIND`, the documentation's "Output formats"
page), so that the schema, the documentation and the files cannot drift apart:

  run          a run record (`hdca_mj.rollout.run_record`; NAME.runs/KEY.json, run.json)
  experiment   an experiment's result (NAME.json: runs, summaries, claims)
  coefficients learned coefficients with their training log (NAME.coefficients.json)
  robust       the robust summary over realizations (robust.json)

Every one of them is checked against its model before it is written (`check`,
`check_record`: a mismatch is a SchemaError, one line naming the file and the field). The models are strict (an unknown key,
or a value of another type, is an error) and describe; they never rewrite: a file is written
from the dict the package builds, never from a model, so a record stays byte for byte what it
was. Keys that exist only in some records are optional here (default None) and said so.
"""
from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag

from hdca_mj.util.schema import FiniteFloat, Strict, WholeNumber

# The run record's format (`hdca_mj.rollout.RECORD_SCHEMA`). hdca-run/2: `start` is always a
# string (`start_label`) and `start_xy` always the start's point; hdca-run/1 had `start` a
# name or [x, y], and no `start_xy`.
RUN_SCHEMA = "hdca-run/2"


def _coordinate(v: float) -> str:
    """A coordinate in a start label: its shortest repr ("13.7", "-0.5", "4" for 4.0), which
    float() reads back to the same float."""
    text = repr(float(v))
    return text[:-2] if text.endswith(".0") else text


def start_label(start: Any) -> str:
    """A start as run records and tables name it: an intersection name, or "x,y" in metres
    from an (x, y) pair or an "x,y" string (each coordinate exact: float() of each part gives
    the point back)."""
    if isinstance(start, str):
        if "," not in start:
            return start
        start = start.split(",")
    return ",".join(_coordinate(float(v)) for v in start)


class Output(Strict):
    """A published output: exactly the declared keys, of exactly the declared types (a key
    that is a Python keyword or a BaseModel name has an alias: "from", "schema")."""


Point = Annotated[list[FiniteFloat], Field(min_length=2, max_length=2,
                                           description="[x, y] in metres")]
Seconds = Annotated[FiniteFloat, Field(description="simulated time, s")]


# ------------------------------------------------------------------------- a run record
class TaskDone(Output):
    """A task the agent completed."""

    name: str = Field(description="the task (a domain task name)")
    time: Seconds


class Candidate(Output):
    """One candidate task of a deliberation (paper, eq. 5)."""

    task: str
    intention: FiniteFloat = Field(description="the task's intention activation")
    distance_term: FiniteFloat = Field(description="the utility's distance term")
    utility: FiniteFloat = Field(description="intention minus the distance term")
    distance_m: FiniteFloat | None = Field(
        None, description="the planned route's length (m); absent for a task with no route")


class TransitionRecord(Output):
    """One mode transition of the agent's hybrid automaton."""

    time: Seconds
    source: str = Field(alias="from", description="the mode left (\"start\" first)")
    to: str = Field(description="the mode entered (a task, or \"finished\")")
    cause: str = Field(description="start, completed, dropped, overtaken, refused:TARGET:"
                       "REASON, blocked:HALLWAY, request:TARGET or request_gone:TARGET")
    deliberated: bool = Field(description="whether the minimal-effort rule deliberated")
    sequence: list[str] | None = Field(
        None, description="deliberated: the task order decided (absent otherwise)")
    precluded: list[str] | None = Field(
        None, description="deliberated: the tasks the decision precluded (absent otherwise)")
    candidates: list[Candidate] | None = Field(
        None, description="deliberated with candidates: each one's utility and parts")
    tie_break_decided: bool | None = Field(
        None, description="with candidates: the tie-break rule chose the first task")


class BeliefEnded(Output):
    """A held belief ran out (world events)."""

    time: Seconds
    event: Literal["belief ended"]
    belief: str
    task: str


class Refused(Output):
    """A target refused service (world events)."""

    time: Seconds
    event: Literal["refused"]
    target: str
    reason: str
    task: str
    interrupted: bool = Field(description="whether it stopped the agent's current task")


class HallwayBlocked(Output):
    """The agent saw a blocked hallway (world events)."""

    time: Seconds
    event: Literal["hallway blocked"]
    hallway: str
    at: Point
    interrupted: bool = Field(description="whether it lengthened the current task's route")


class HallwayClear(Output):
    """A hallway seen blocked was seen clear again (world events)."""

    time: Seconds
    event: Literal["hallway clear"]
    hallway: str


Perceived = Annotated[Union[Annotated[BeliefEnded, Tag("belief ended")],
                            Annotated[Refused, Tag("refused")],
                            Annotated[HallwayBlocked, Tag("hallway blocked")],
                            Annotated[HallwayClear, Tag("hallway clear")]],
                      Discriminator("event")]


class RequestRecord(Output):
    """One request of a run with requests over time (`hdca_mj.request_records`)."""

    target: str = Field(description="the target it arrived at")
    arrival_s: Seconds
    start_s: FiniteFloat | None = Field(description="when the serving courier began it (its "
                                        "transition into the target's task; the arrival if "
                                        "already on it); not served: the first courier's; "
                                        "null: none began it")
    service_s: FiniteFloat | None = Field(description="when it was served; null: not served")
    served_by: WholeNumber | None = Field(description="the serving courier's index")
    wait_s: FiniteFloat | None = Field(description="service_s - arrival_s; null: not served")
    also_began: list[WholeNumber] = Field(description="other couriers on the target's task "
                                          "between the arrival and the service")


class RequestSeen(Output):
    """The agent perceived new open requests at a target."""

    time: Seconds
    event: Literal["request"]
    target: str
    task: str
    open: WholeNumber = Field(description="the open requests perceived there")
    reopened: bool = Field(description="whether the task was believed done (now reopened)")


class RequestInterrupted(Output):
    """A request's task became a candidate and interrupted the current task."""

    time: Seconds
    event: Literal["request interrupted"]
    target: str
    task: str


class RequestGone(Output):
    """The agent perceived a request it believed open served (by another courier)."""

    time: Seconds
    event: Literal["request gone"]
    target: str
    task: str
    interrupted: bool = Field(description="whether it was the current task")


RequestPerceived = Annotated[Union[Annotated[RequestSeen, Tag("request")],
                                   Annotated[RequestInterrupted, Tag("request interrupted")],
                                   Annotated[RequestGone, Tag("request gone")]],
                             Discriminator("event")]


class RunNoise(Output):
    """The realization a noisy run belongs to."""

    level: str = Field(description="the noise level (assets/noise.toml)")
    realization: WholeNumber = Field(description="the realization seed (1..N)")


class Provenance(BaseModel):
    """What made an output (`hdca_mj.harness.provenance`): never part of a config_hash.
    Open: the library versions it lists may grow."""

    model_config = ConfigDict(extra="allow", frozen=True)

    command: str
    package: str
    version: str
    git: dict[str, Any] | None = Field(description="{commit, dirty}; null outside a checkout")
    python: str
    platform: str
    inputs: dict[str, dict[str, str]] = Field(description="label: {path, sha256}")


class RunRecord(Output):
    """A run record (format "hdca-run/2"): one agent's errand run from one start.

    Written as NAME.runs/KEY.json by `hdca experiment`/`reproduce`/`ablate` (with `seed`,
    `config_hash` and, for a noisy realization, `noise`) and as run.json by `hdca run` (with
    `seed`, `config_hash` and `provenance`)."""

    what: ClassVar[str] = "a run record"
    schema_: Literal["hdca-run/2"] = Field(alias="schema",
                                           description="the record's format and version")
    world: str | None = Field(description="the world's name (office, clinic, ...)")
    domain: str = Field(description="the domain's name (office_errands, ...)")
    agent: str = Field(description="the agent kind (AR, ANR, AL, ...)")
    start: str = Field(description="the start: an intersection's name or \"x,y\" in "
                       "metres (\"13.7,6.4\"), always a string; what tables and claims key on")
    start_xy: Point = Field(description="the start's point: the named intersection's centre, "
                            "or the point itself (before any start jitter of a noisy run)")
    status: Literal["completed", "timeout", "failed"]
    reason: str | None = Field(description="why the run failed or timed out; null if "
                               "completed")
    completion_time_s: FiniteFloat | None = Field(
        description="when the agent finished (s); null if it did not")
    tasks: list[TaskDone] = Field(description="the tasks done, in order, with their times")
    sequence: list[str] = Field(description="the task names of `tasks`")
    redundant_count: WholeNumber = Field(description="tasks done of the domain's redundancy "
                                         "sets, over all sets")
    redundant_tasks: list[WholeNumber] = Field(description="tasks done per redundancy set")
    redundant_by_set: dict[str, WholeNumber] = Field(
        description="tasks done per redundancy set, by the set's name")
    pen_tasks: WholeNumber = Field(description="deprecated alias of redundant_count")
    errands_done: bool = Field(description="every errand of the world was done")
    transitions: list[TransitionRecord]
    deliberations: WholeNumber = Field(description="deliberated transitions")
    min_clearance_m: FiniteFloat | None = Field(
        description="the least clearance of the courier's footprint from the office (m)")
    wall_contact_steps: WholeNumber = Field(description="control ticks ending in a contact "
                                            "with the office")
    braking_ticks: WholeNumber = Field(description="control ticks the navigator braked")
    contact_intervals_s: list[Annotated[list[FiniteFloat], Field(min_length=2, max_length=2)]]\
        = Field(description="each run of contact ticks, [t0, t1] s")
    perceived: list[Perceived] | None = Field(
        None, description="a world with events: what the agent perceived")
    interruptions: WholeNumber | None = Field(
        None, description="a world with events: transitions caused by an event")
    requests: list[RequestRecord] | None = Field(
        None, description="requests over time: every request of the run (the same list in "
        "every courier's record)")
    request_perceptions: list[RequestPerceived] | None = Field(
        None, description="requests over time: what the agent perceived of them")
    courier_contact_steps: WholeNumber | None = Field(
        None, description="several couriers: control ticks ending in a contact with another "
        "courier (a contact fails the run)")
    courier_contact_intervals_s: list[Annotated[list[FiniteFloat],
                                                Field(min_length=2, max_length=2)]] | None = \
        Field(None, description="several couriers: each run of courier-contact ticks, [t0, t1] s")
    min_courier_gap_m: FiniteFloat | None = Field(
        None, description="several couriers: the least distance between this courier's "
        "footprint and another's (m; negative: the footprint circles overlapped)")
    waited_s: FiniteFloat | None = Field(
        None, description="several couriers: time spent waiting at a target another held (s)")
    yielded_s: FiniteFloat | None = Field(
        None, description="several couriers: time spent yielding to a courier of lower index "
        "(s)")
    detours: WholeNumber | None = Field(
        None, description="several couriers: deadlock detours taken")
    placed_at: Point | None = Field(
        None, description="several couriers from one start: where this one was placed")
    seed: WholeNumber | None = Field(None, description="the heading seed (0: east; experiment "
                                     "and `hdca run` records)")
    config_hash: str | None = Field(None, description="the hash of what determines the record "
                                    "(resume; experiment and `hdca run` records)")
    noise: RunNoise | None = Field(None, description="a noisy realization's run")
    provenance: Provenance | None = Field(None, description="`hdca run`'s run.json")


# --------------------------------------------------------------- training and coefficients
class TrainingRun(Output):
    """One BI / HBI training run."""

    run: WholeNumber
    status: Literal["completed", "timeout", "failed"]
    completion_time_s: FiniteFloat | None
    redundant_count: WholeNumber
    redundant_by_set: dict[str, WholeNumber]
    pen_tasks: WholeNumber = Field(description="deprecated alias of redundant_count")
    sequence: list[str]
    criterion_met: bool


class Demonstration(Output):
    """One run of the graded_ground extension's demonstrator."""

    start: str | Point
    status: Literal["completed", "timeout", "failed"]
    completion_time_s: FiniteFloat | None
    sequence: list[str]


class Demonstrations(Output):
    agent: str
    runs: list[Demonstration]
    n_runs: WholeNumber
    choices: WholeNumber


class TrainingLog(Output):
    """How the learner was trained."""

    method: Literal["hebbian", "bi", "hbi"]
    start: str | Point = Field(description="the training start, as the experiment file has "
                               "it (a name or [x, y])")
    runs: list[TrainingRun]
    stopped: str = Field(description="criterion met, max_runs (N) reached, or end of route")
    n_runs: WholeNumber | None = Field(None, description="BI / HBI: training runs")
    route_time_s: FiniteFloat | None = Field(None, description="hebbian: the route's time")
    coactive_steps: WholeNumber | None = Field(None, description="hebbian: co-active steps")
    demonstrations: Demonstrations | None = None


Matrix = list[list[FiniteFloat]]


class Coefficients(Output):
    """Learned coefficients (NAME.coefficients.json, `hdca train`'s file)."""

    what: ClassVar[str] = "a coefficients file"
    format: str
    domain: str
    tasks: list[str]
    learning: list[Literal["hebbian", "bi"]]
    sigma: Matrix
    belief: Matrix
    belief_bar: Matrix
    graded: Matrix | None = None
    training: TrainingLog
    config_hash: str | None = None
    content_hash: str | None = Field(None, description="a digest of the learned values "
                                     "themselves: a file edited after training is refused")
    provenance: Provenance | None = None


# -------------------------------------------------------------------- an experiment result
class SetSummary(Output):
    exactly_one: WholeNumber = Field(description="runs doing exactly one task of the set")
    all: WholeNumber = Field(description="runs doing every task of the set")
    preferred_only: WholeNumber = Field(description="runs doing the preferred task (highest "
                                        "initial intention) and no other of the set")


class RequestsSummary(Output):
    """The requests of runs (`hdca_mj.request_records.summary`)."""

    requests: WholeNumber
    served: WholeNumber
    mean_wait_s: FiniteFloat | None = Field(description="mean wait of the served (s)")
    worst_wait_s: FiniteFloat | None = Field(description="longest wait of the served (s)")
    contested: WholeNumber = Field(description="requests another courier went for too")


class AgentSummary(Output):
    """One agent's test runs, summarised."""

    runs: WholeNumber
    completed: WholeNumber
    timeouts: WholeNumber
    mean_completion_s: FiniteFloat | None
    mean_completion_ci95_s: list[FiniteFloat] | None = Field(
        description="95% Student's t interval of the mean; null for fewer than two runs")
    sd_completion_s: FiniteFloat | None
    range_completion_s: list[FiniteFloat] | None
    redundancy: dict[str, SetSummary] = Field(description="per redundancy set, by name")
    one_of_each_set: WholeNumber
    exactly_one_pen: WholeNumber = Field(description="deprecated (the first set's exactly_one)")
    both_pens: WholeNumber = Field(description="deprecated (the first set's all)")
    ao_not_sc: WholeNumber = Field(description="deprecated (the first set's preferred_only)")
    min_clearance_m: FiniteFloat | None
    deliberated_transitions: WholeNumber
    tie_break_decided: WholeNumber
    interruptions: WholeNumber | None = Field(None, description="worlds with events")
    interrupted_runs: WholeNumber | None = None
    interruptions_deliberated: WholeNumber | None = None
    perceived: dict[str, WholeNumber] | None = None
    sequences: dict[str, WholeNumber] | None = None
    requests: RequestsSummary | None = Field(None, description="requests over time: over "
                                             "every request of the agent's runs")


class ClaimVerdict(Output):
    """One claim of the experiment file, checked against the runs (`hdca_mj.harness.claims`)."""

    id: str
    section: str
    claim: str
    paper: str = Field(description="the paper's figure")
    agent: str
    predicate: str
    min: FiniteFloat | None
    max: FiniteFloat | None
    ours: str = Field(description="the measured figure, as text")
    holds: bool | None = Field(description="null: reported, not thresholded")
    count: WholeNumber | None = Field(None, description="runs where the predicate holds")
    of: WholeNumber | None = Field(None, description="runs counted")
    value: FiniteFloat | None = Field(None, description="a value predicate's figure (null: "
                                      "a run did not complete)")


class ExperimentNoise(Output):
    """A realization's noise (`hdca_mj.noise.Noise.to_dict()`)."""

    level: str = Field(description="the noise level (assets/noise.toml)")
    realization: WholeNumber = Field(description="the realization seed (1..N)")
    parameters: dict[str, FiniteFloat] = Field(description="the level's standard deviations")


class ExperimentResult(Output):
    """An experiment's result (NAME.json): its training, runs, summaries and claims."""

    what: ClassVar[str] = "an experiment result"
    experiment: str = Field(description="the experiment's name (its file's, or NAME:CASE)")
    section: str = Field(description="the paper's section (5.1, 5.2, 5.3, ...)")
    description: str
    variant: str | None = Field(description="the variant's name (an ablation), or null")
    method: Literal["hebbian", "bi", "hbi"] = Field(description="how the learner is trained")
    learner: str = Field(description="the agent kind that learns")
    agents: list[str] = Field(description="the agent kinds tested")
    train_start: str | Point = Field(description="as the experiment file has it")
    test_starts: list[str | Point] = Field(description="as the experiment file has them")
    seeds: list[WholeNumber] = Field(description="the heading seeds of the test runs")
    training: TrainingLog
    case: str | None = Field(None, description="the case of a multi-case experiment")
    events: list[dict[str, Any]] | None = Field(None, description="the declared world events")
    summary: dict[str, AgentSummary] = Field(description="per agent")
    redundant_sets: list[list[str]] = Field(description="the domain's redundancy sets, each "
                                            "with its preferred task first")
    redundant_set_names: list[str]
    abbreviations: dict[str, str] = Field(description="task: its short name in the tables")
    runs: list[RunRecord] = Field(description="the test runs: agent by agent, start by start, "
                                  "seed by seed")
    extra_starts: list[str | Point] | None = None
    extra_seeds: list[WholeNumber] | None = None
    extra_summary: dict[str, AgentSummary] | None = None
    extra_runs: list[RunRecord] | None = None
    claims: list[ClaimVerdict] = Field(description="each claim of the file, checked")
    noise: ExperimentNoise | None = Field(None, description="one realization's noise")
    provenance: Provenance | None = None


# --------------------------------------------------------------------------- robust.json
class Figure(Output):
    """A figure over realizations: each one's value, their mean and 95% t interval."""

    values: list[FiniteFloat | None]
    mean: FiniteFloat | None
    ci95: list[FiniteFloat] | None
    missing: WholeNumber | None = Field(None, description="realizations without a value")
    of: list[WholeNumber | None] | None = Field(None, description="a count's runs, per "
                                                "realization")


class TrainingFigure(Figure):
    stopped: list[str | None]


class RobustClaim(Output):
    id: str
    section: str
    claim: str
    paper: str
    min: FiniteFloat | None
    max: FiniteFloat | None
    thresholded: bool
    holds_in: WholeNumber | None = Field(None, description="realizations where it holds")
    of: WholeNumber | None = None
    share: FiniteFloat | None = None
    ci95: list[FiniteFloat] | None = Field(None, description="95% Wilson interval of share")
    every: bool | None = None
    robust: bool | None = Field(None, description="by robust_rule")
    figure: Figure
    ours: list[str]


class RobustAgent(Output):
    runs: WholeNumber
    completed: Figure
    mean_completion_s: Figure


class RobustExperiment(Output):
    experiment: str
    section: str
    claims: list[RobustClaim]
    agents: dict[str, RobustAgent]
    training_runs: TrainingFigure


class RobustNoise(Output):
    level: str
    parameters: dict[str, FiniteFloat]


class RobustSummary(Output):
    """robust.json: what holds across realizations (`hdca_mj.harness.robust`)."""

    what: ClassVar[str] = "a robust summary"
    noise: RobustNoise
    realizations: WholeNumber
    realization_seeds: list[WholeNumber]
    folders: list[str]
    share_interval: str
    figure_interval: str
    robust_rule: str
    experiments: list[RobustExperiment]


# -------------------------------------------------------------- a team experiment's NAME.json
class TeamRequest(RequestRecord):
    """One request of a team run (`hdca_mj.teams.request_summary`)."""

    went_for: dict[str, FiniteFloat] = Field(description="other couriers (index) that went "
                                             "for it: s on its target's task between arrival "
                                             "and service, not standing yielding it")


class TeamRequestSummary(Output):
    """A team run's requests."""

    requests: WholeNumber = Field(description="requests declared")
    served: WholeNumber = Field(description="requests served")
    mean_wait_s: FiniteFloat | None = Field(description="mean wait of the served (s)")
    worst_wait_s: FiniteFloat | None = Field(description="worst wait (s)")
    contested: WholeNumber = Field(description="requests another courier went for")


class TeamService(Output):
    """Who served an errand first."""

    courier: WholeNumber = Field(description="the courier's index")
    target: str = Field(description="the target it served it at")
    time: Seconds


class TeamVisit(Output):
    """A service: an errand at a target by a courier, at a time (`env.task.served`)."""

    errand: str = Field(description="the errand")
    target: str = Field(description="the target")
    courier: WholeNumber = Field(description="the courier's index")
    time: Seconds


class TeamRun(Output):
    """One team run (`hdca_mj.teams.team_record`)."""

    agent: str = Field(description="the agent kind, or greedy (the baseline)")
    couriers: WholeNumber = Field(description="couriers in the team")
    communication: bool = Field(description="team beliefs' messages on")
    starts: list[str] = Field(description="each courier's start")
    status: Literal["completed", "failed", "timeout"]
    statuses: list[str] = Field(description="each courier's run status")
    errands_served: WholeNumber
    errands: WholeNumber = Field(description="the world's errands")
    makespan_s: FiniteFloat | None = Field(description="when the last errand was served")
    finished_s: FiniteFloat | None = Field(description="when the last courier finished")
    total_distance_m: FiniteFloat = Field(description="paths until each finished, summed")
    distance_m: list[FiniteFloat] = Field(description="each courier's path")
    tasks_done_twice: WholeNumber = Field(description="errands a second courier went for")
    done_twice: list[str] = Field(description="those errands")
    duplicate_visits: list[TeamVisit] = Field(description="visits refused: done by a "
                                              "teammate")
    redundant_count: WholeNumber
    served_twice_by_one: WholeNumber
    idle_s: list[FiniteFloat] = Field(description="each courier's idle time")
    served_by: dict[str, TeamService] = Field(description="errand: its first service")
    sequences: list[list[str]] = Field(description="each courier's task sequence")
    courier_contact_steps: WholeNumber
    requests: list[TeamRequest] | None = Field(None, description="requests over time")
    request_summary: TeamRequestSummary | None = None
    start_set: WholeNumber = Field(description="the seeded start set")


class TeamGroup(Output):
    """The means over the runs of one (agent, couriers, communication)."""

    agent: str
    couriers: WholeNumber
    communication: bool
    runs: WholeNumber
    completed: WholeNumber
    makespan_mean_s: FiniteFloat | None
    makespan_sd_s: FiniteFloat | None
    total_distance_mean_m: FiniteFloat | None
    tasks_done_twice_mean: FiniteFloat | None
    runs_without_twice: WholeNumber
    idle_mean_s: FiniteFloat | None
    served_twice_by_one_mean: FiniteFloat | None
    runs_all_served: WholeNumber | None = Field(None, description="with requests: runs that "
                                                "served every request")
    requests: WholeNumber | None = None
    requests_served: WholeNumber | None = None
    mean_wait_s: FiniteFloat | None = None
    worst_wait_s: FiniteFloat | None = None
    contested: WholeNumber | None = None
    contested_share: FiniteFloat | None = None


class TeamClaim(Output):
    """A team claim, checked (`hdca_mj.harness.team.evaluate`)."""

    id: str
    section: Literal["team"]
    claim: str
    predicate: str
    agent: str
    couriers: WholeNumber
    communication: bool
    ours: str = Field(description="the figure, as text")
    value: FiniteFloat | None
    paper: str = Field(description="the bound, as text")
    bound: str
    holds: bool | None


class TeamResult(Output):
    """A team experiment's result (NAME.json, `hdca_mj.harness.team`)."""

    what: ClassVar[str] = "a team experiment result"
    experiment: str
    kind: Literal["team"]
    description: str
    domain: str
    world: str
    settings: dict[str, Any] = Field(description="the file's [team] table and the domain's "
                                     "team parameters")
    wall_s: FiniteFloat = Field(description="wall time, s")
    workers: WholeNumber
    groups: list[TeamGroup]
    claims: list[TeamClaim]
    runs: list[TeamRun]
    provenance: Provenance | None = None


# ------------------------------------------------------------------------------ the kinds
MODELS: dict[str, type[Output]] = {"run": RunRecord, "experiment": ExperimentResult,
                                   "coefficients": Coefficients, "robust": RobustSummary,
                                   "team": TeamResult}
FILES = {"run": "NAME.runs/KEY.json, run.json", "experiment": "NAME.json",
         "coefficients": "NAME.coefficients.json", "robust": "robust.json", "team": "NAME.json (a team experiment)"}


class SchemaError(ValueError):
    """An output that does not match its model (one line: file, field, problem)."""


def model_for(kind: str) -> type[Output]:
    """The model of an output kind; ValueError naming the valid choices otherwise."""
    if kind not in MODELS:
        raise ValueError(f"schema {kind!r}: valid choices are {', '.join(MODELS)}")
    return MODELS[kind]


def json_schema(kind: str) -> dict:
    """The JSON Schema (draft 2020-12, pydantic's `model_json_schema`) of an output kind."""
    model = model_for(kind)
    schema = model.model_json_schema(by_alias=True)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "$id": f"hdca-mujoco/{kind}.schema.json", **schema}


def check(kind: str, data: Any, source: str = "") -> None:
    """`data` validated against the model of `kind`; SchemaError (one line) otherwise."""
    from hdca_mj.util.schema import parse
    parse(model_for(kind), data, source or kind, SchemaError)


def check_record(record: Any, source: str = "run record") -> None:
    """A run record validated against `RunRecord` (what is written is checked first)."""
    check("run", record, source)
