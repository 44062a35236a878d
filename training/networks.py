"""The H-MAPPO-LSTM networks (paper §4.1-4.2; docs/spaces.md), plain PyTorch.

Actor, one per level (or per agent):

    obs -> encoder -> 2-layer LSTM(256) -> FC 128 -> FC 64 (ReLU) -> logits over the level's heads, masked

- The encoder reads the level's observation layout (`firefight/levels/obs_spec.py::level_specs`). Each
  entity segment (hotspot, base, UAV, source, neighbour slots) goes through a 1-D CNN over its
  slots: two convolutions of kernel 1, i.e. one small MLP shared by every slot (the paper's
  "two-layer CNN on the wildfire situation"), flattened so that the slot order the heads refer to
  is kept. The vector segments (mission time, base status, the UA's own state and BA command) go
  through a 3-layer MLP. The two are concatenated.
- Heads: one linear layer gives every head's logits side by side in the order of the level's
  `heads` (CCA: K heads of M bases; BA: UAV then hotspot; UA: macro then source). Entries the mask
  rules out are set to `MASKED`, so a softmax gives them probability 0 and argmax never picks them;
  `firefight/levels/agent.py::select` samples each applicable head.
- Recurrent state: `(h, c)`, each `(B, layers, hidden)`, batch-first, passed in and returned
  explicitly (never kept in the module), so one module serves any number of agents.

Two forms of the same weights:

- `Actor`, the training form: `forward(obs, mask, state)` for one step and `forward_sequence` for
  sequences (one `nn.LSTM` call over T steps, as PPO's recurrent mini-batches need; sequences are
  chunked at episode boundaries, so no reset happens inside one).
- `StepActor` (`Actor.step_form()`), the deployment form that `export_actor` scripts to TorchScript:
  the same weights in fewer operations, since at batch 1 on one CPU thread each operation's fixed
  cost is a large part of a call: each LSTM layer one product over [x, h] (`FusedLSTMCell`; a call
  to `nn.LSTM` costs far more there, oneDNN's set-up), and a small encoder (the UA's at the
  paper's sizes) folded into three dense layers (`DenseEncoder`). The same function to float
  rounding.

Critic, one per level, shared by its agents: input -> FC 512 -> 2-layer LSTM(512) -> FC 256/128/64 -> 1.

    spec = level_specs(load_levels(), "static")["ua"]
    actor = Actor(spec)
    logits, state = actor(obs, mask, actor.initial_state(obs.shape[0]))
    export_actor(actor, "ua.pt")            # loadable with torch.jit.load alone
"""

from __future__ import annotations

import copy
import warnings

import torch
from torch import Tensor, nn

MASKED = -1e9  # the logit of an action the mask rules out
# torch 2.13 marks torch.jit deprecated in favour of torch.export; TorchScript stays the exported format
warnings.filterwarnings("ignore", message=r"`torch\.jit\.(load|save|script)` is deprecated", category=DeprecationWarning)


def lstm_step(lstm: nn.LSTM, x: Tensor, h: Tensor, c: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """One step of an nn.LSTM through its weights as cells: x (B, in), h and c (B, layers, hidden)
    -> top output, new h, new c. The same math as `lstm` on a length-1 sequence (to float
    rounding), several times faster at small batches on CPU (nn.LSTM's fixed cost per call)."""
    hs, cs = [], []
    for k in range(lstm.num_layers):
        hk, ck = torch.lstm_cell(x, (h[:, k], c[:, k]), getattr(lstm, f"weight_ih_l{k}"), getattr(lstm, f"weight_hh_l{k}"),
                                 getattr(lstm, f"bias_ih_l{k}"), getattr(lstm, f"bias_hh_l{k}"))
        hs.append(hk)
        cs.append(ck)
        x = hk
    return x, torch.stack(hs, 1), torch.stack(cs, 1)


class SlotCNN(nn.Module):
    """A 1-D CNN over the slots of one entity segment of the observation: two convolutions of
    kernel 1 along the slot axis (written as linear layers over each slot's features, the same
    operation), ReLU, flattened to (B, slots * channels)."""

    def __init__(self, offset: int, slots: int, width: int, channels: int):
        super().__init__()
        self.offset, self.slots, self.width, self.channels = offset, slots, width, channels
        self.conv1 = nn.Linear(width, channels)
        self.conv2 = nn.Linear(channels, channels)

    def forward(self, obs: Tensor) -> Tensor:
        b = obs.shape[0]
        x = obs[:, self.offset:self.offset + self.slots * self.width].reshape(b, self.slots, self.width)
        x = torch.relu(self.conv2(torch.relu(self.conv1(x))))
        return x.reshape(b, self.slots * self.channels)


class Encoder(nn.Module):
    """Entity segments through their SlotCNNs, vector segments through a 3-layer MLP, concatenated."""

    def __init__(self, spec: dict, channels: int = 32, vector_hidden: int = 64):
        super().__init__()
        cnns, vector, offset = [], [], 0
        for seg in spec["segments"]:
            width = len(seg["fields"])
            if seg["kind"] == "entity":
                cnns.append(SlotCNN(offset, seg["slots"], width, channels))
            else:
                vector += range(offset, offset + seg["slots"] * width)
            offset += seg["slots"] * width
        if offset != spec["obs"]:
            raise ValueError(f"segments cover {offset} features, the observation has {spec['obs']}")
        self.slot_cnns = nn.ModuleList(cnns)
        self.register_buffer("vector_index", torch.tensor(vector, dtype=torch.long))
        self.mlp = nn.Sequential(nn.Linear(len(vector), vector_hidden), nn.ReLU(),
                                 nn.Linear(vector_hidden, vector_hidden), nn.ReLU(),
                                 nn.Linear(vector_hidden, vector_hidden), nn.ReLU())
        self.out_features = sum(c.slots * channels for c in cnns) + vector_hidden

    def forward(self, obs: Tensor) -> Tensor:
        parts: list[Tensor] = []
        for cnn in self.slot_cnns:
            parts.append(cnn(obs))
        parts.append(self.mlp(obs.index_select(1, self.vector_index)))
        return torch.cat(parts, 1)


class Actor(nn.Module):
    """The training form of a level's policy (see the module docstring)."""

    def __init__(self, spec: dict, hidden: int = 256, layers: int = 2, fc: tuple[int, int] = (128, 64),
                 channels: int = 32, vector_hidden: int = 64, core: str = "lstm", agents: int = 0):
        super().__init__()
        if core not in ("lstm", "mlp"):
            raise ValueError(f"actor core {core!r}: expected 'lstm' or 'mlp'")
        self.spec = spec
        self.config = {"hidden": hidden, "layers": layers, "fc": list(fc), "channels": channels,
                       "vector_hidden": vector_hidden, "core": core, "agents": agents}
        self.core = core
        # an MLP core (ablation A3) carries a dummy (B, 1, 1) state so the signature stays the same
        self.hidden, self.layers = (hidden, layers) if core == "lstm" else (1, 1)
        self.encoder = Encoder(spec, channels, vector_hidden)
        # a shared actor's agent id: a learnt vector added to the encoding (= a one-hot id input)
        self.agent_embedding = nn.Embedding(agents, self.encoder.out_features) if agents else None
        if core == "lstm":
            self.lstm = nn.LSTM(self.encoder.out_features, hidden, layers, batch_first=True)
        else:  # A3: the LSTM replaced by a 3-layer MLP of `hidden`
            self.mlp = nn.Sequential(nn.Linear(self.encoder.out_features, hidden), nn.ReLU(),
                                     nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU())
        self.fc = nn.Sequential(nn.Linear(hidden, fc[0]), nn.ReLU(), nn.Linear(fc[0], fc[1]), nn.ReLU())
        self.head = nn.Linear(fc[1], spec["outputs"])
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """MAPPO's initialisation: orthogonal weights (gain sqrt 2 before ReLUs, 0.01 for the heads,
        so a fresh policy is near uniform and its choices still depend on what it observes), zero
        biases; the LSTM keeps PyTorch's."""
        extra = [*self.mlp.modules()] if self.core == "mlp" else []
        for module in [*self.encoder.modules(), *extra, *self.fc.modules()]:
            if isinstance(module, nn.Linear):
                nn.init.orthogonal_(module.weight, gain=2 ** 0.5)
                nn.init.zeros_(module.bias)
        nn.init.orthogonal_(self.head.weight, gain=0.01)
        nn.init.zeros_(self.head.bias)
        if self.agent_embedding is not None:
            nn.init.normal_(self.agent_embedding.weight, std=0.1)

    def initial_state(self, batch: int) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.layers, self.hidden)
        return z, z.clone()

    def forward(self, obs: Tensor, mask: Tensor, state: tuple[Tensor, Tensor], agent: Tensor | None = None):
        """One step: obs (B, D), mask (B, A) bool -> logits (B, A), new state. `agent` (B,) long:
        the agent ids of a shared actor with ids."""
        logits, state = self.forward_sequence(obs[:, None], mask[:, None], state, agent)
        return logits[:, 0], state

    def forward_sequence(self, obs: Tensor, mask: Tensor, state: tuple[Tensor, Tensor], agent: Tensor | None = None):
        """T steps: obs (B, T, D), mask (B, T, A) -> logits (B, T, A), the state after the last."""
        b, t, d = obs.shape
        z = self.encoder(obs.reshape(b * t, d)).reshape(b, t, -1)
        if self.agent_embedding is not None:
            z = z + self.agent_embedding(agent)[:, None]
        if self.core == "mlp":
            return self.head(self.fc(self.mlp(z))).masked_fill(~mask, MASKED), state
        h, c = state
        if t == 1:  # one step (collection): the cells, nn.LSTM's per-call cost avoided
            y, h, c = lstm_step(self.lstm, z[:, 0], h, c)
            return self.head(self.fc(y[:, None])).masked_fill(~mask, MASKED), (h, c)
        y, (h, c) = self.lstm(z, (h.transpose(0, 1).contiguous(), c.transpose(0, 1).contiguous()))
        logits = self.head(self.fc(y)).masked_fill(~mask, MASKED)
        return logits, (h.transpose(0, 1), c.transpose(0, 1))

    def step_form(self, agent: int = 0) -> nn.Module:
        """The deployment form; a shared actor with ids gets agent `agent`'s id baked in."""
        return StepActor(self, agent) if self.core == "lstm" else StepMLPActor(self, agent)


class FusedLSTMCell(nn.Module):
    """One LSTM layer's step as one matrix product: [x, h] @ [W_ih; W_hh]^T + (b_ih + b_hh), then
    the gates (i, f, g, o, PyTorch's order). `input_shift` (the agent id's code, added to the
    layer's input) is folded into the bias: W_ih (x + a) = W_ih x + W_ih a."""

    def __init__(self, lstm: nn.LSTM, k: int, input_shift: Tensor):
        super().__init__()
        w_ih, w_hh = getattr(lstm, f"weight_ih_l{k}").detach(), getattr(lstm, f"weight_hh_l{k}").detach()
        bias = getattr(lstm, f"bias_ih_l{k}").detach() + getattr(lstm, f"bias_hh_l{k}").detach()
        if k == 0:
            bias = bias + w_ih @ input_shift
        self.hidden = lstm.hidden_size
        self.weight = nn.Parameter(torch.cat([w_ih, w_hh], 1).t().contiguous())  # (in + H, 4H), as addmm reads it
        self.bias = nn.Parameter(bias)

    def forward(self, x: Tensor, h: Tensor, c: Tensor) -> tuple[Tensor, Tensor]:
        H = self.hidden
        gates = torch.addmm(self.bias, torch.cat([x, h], 1), self.weight)
        s = torch.sigmoid(gates)  # i, f and o; one call over all four beats three (g's is unused)
        c = torch.addcmul(s[:, H:2 * H] * c, s[:, :H], torch.tanh(gates[:, 2 * H:3 * H]))
        return s[:, 3 * H:] * torch.tanh(c), c


class DenseEncoder(nn.Module):
    """An Encoder folded into three dense layers, obs -> ReLU -> ReLU -> ReLU: every slot's two
    convolutions and the vector MLP's three layers side by side in block-diagonal matrices, the
    slots' third layer an identity (ReLU of a ReLU's output is itself). The same function; its
    matrices hold zeros, so it pays only where the encoder is small (see StepActor)."""

    def __init__(self, encoder: Encoder, obs: int):
        super().__init__()
        f = encoder.out_features
        w = [torch.zeros(f, obs), torch.zeros(f, f), torch.zeros(f, f)]
        b = [torch.zeros(f), torch.zeros(f), torch.zeros(f)]
        o = 0
        with torch.no_grad():
            for cnn in encoder.slot_cnns:
                for s in range(cnn.slots):
                    rows = slice(o, o + cnn.channels)
                    w[0][rows, cnn.offset + s * cnn.width:cnn.offset + (s + 1) * cnn.width] = cnn.conv1.weight
                    b[0][rows] = cnn.conv1.bias
                    w[1][rows, rows] = cnn.conv2.weight
                    b[1][rows] = cnn.conv2.bias
                    w[2][rows, rows] = torch.eye(cnn.channels)
                    o += cnn.channels
            v = slice(o, f)
            w[0][v, encoder.vector_index] = encoder.mlp[0].weight
            for k, layer in enumerate((encoder.mlp[0], encoder.mlp[2], encoder.mlp[4])):
                if k:
                    w[k][v, v] = layer.weight
                b[k][v] = layer.bias
        self.weights = nn.ParameterList([nn.Parameter(m.t().contiguous()) for m in w])
        self.biases = nn.ParameterList([nn.Parameter(x) for x in b])

    def forward(self, obs: Tensor) -> Tensor:
        x = obs
        for w, b in zip(self.weights, self.biases):
            x = torch.relu(torch.addmm(b, x, w))
        return x


class StepActor(nn.Module):
    """The deployment form: the Actor's weights in as few operations as a call at batch 1 allows,
    since each costs microseconds of dispatch there, about what reading 0.1 MB of weights does:

    - each LSTM layer one product (FusedLSTMCell);
    - the encoder folded into three dense layers (DenseEncoder) where that adds few weights: when
      the folded matrices hold at most a quarter of the LSTM's weights (the UA's 0.11 at every
      scale; the BA's 0.65 and the CCA's 1.7-2.4 keep their own layers, whose zeros would cost more
      reading than the operations saved; bench/bench_policy.py times both forms).

    The same function as the training form up to float rounding (the export check compares them)."""

    def __init__(self, actor: Actor, agent: int = 0):
        super().__init__()
        self.hidden, self.layers = actor.hidden, actor.layers
        self.masked = MASKED
        f, lstm = actor.encoder.out_features, actor.lstm
        folded = actor.spec["obs"] * f + 2 * f * f
        small = folded * 4 <= sum(p.numel() for p in lstm.parameters())
        self.encoder = DenseEncoder(actor.encoder, actor.spec["obs"]) if small else copy.deepcopy(actor.encoder)
        self.cells = nn.ModuleList([FusedLSTMCell(lstm, k, _agent_code(actor, agent)) for k in range(actor.layers)])
        self.fc = copy.deepcopy(actor.fc)
        self.head = copy.deepcopy(actor.head)

    @torch.jit.export
    def initial_state(self, batch: int) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.layers, self.hidden)
        return z, z.clone()

    def forward(self, obs: Tensor, mask: Tensor, state: tuple[Tensor, Tensor]) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        h, c = state
        x = self.encoder(obs)
        hs: list[Tensor] = []
        cs: list[Tensor] = []
        k = 0
        for cell in self.cells:
            x, ck = cell(x, h[:, k], c[:, k])
            hs.append(x)
            cs.append(ck)
            k += 1
        logits = self.head(self.fc(x)).masked_fill(~mask, self.masked)
        return logits, (torch.stack(hs, 1), torch.stack(cs, 1))


def _agent_code(actor: Actor, agent: int) -> Tensor:
    """What the agent id adds to the encoding (zeros without ids)."""
    if actor.agent_embedding is None:
        return torch.zeros(actor.encoder.out_features)
    return actor.agent_embedding.weight[agent].detach().clone()


class StepMLPActor(nn.Module):
    """The deployment form of an MLP-core actor (A3): its (B, 1, 1) state passes through unchanged."""

    def __init__(self, actor: Actor, agent: int = 0):
        super().__init__()
        self.hidden, self.layers = actor.hidden, actor.layers
        self.masked = MASKED
        self.encoder = copy.deepcopy(actor.encoder)
        self.register_buffer("agent_code", _agent_code(actor, agent))
        self.mlp = copy.deepcopy(actor.mlp)
        self.fc = copy.deepcopy(actor.fc)
        self.head = copy.deepcopy(actor.head)

    @torch.jit.export
    def initial_state(self, batch: int) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.layers, self.hidden)
        return z, z.clone()

    def forward(self, obs: Tensor, mask: Tensor, state: tuple[Tensor, Tensor]) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        x = self.mlp(self.encoder(obs) + self.agent_code)
        return self.head(self.fc(x)).masked_fill(~mask, self.masked), state


class Critic(nn.Module):
    """A level's value function on the centralised input (firefight/runtime/centralised.py::critic_input):
    a trunk FC 512 -> 2-layer LSTM(512), then the head FC 256/128/64 -> 1. State (h, c), each
    (B, layers, hidden).

    The trunk sees the global input only, so it runs once per environment at each of the level's
    decision steps however many agents decide. With `agents` > 0 the head gives one value per agent
    (the value of the agent's own reward): the trunk's output plus a learnt per-agent vector, which
    is the head's first layer on the output concatenated with the agent's one-hot id.
    `core="mlp"` (A3) replaces the LSTM with a 3-layer MLP and carries a dummy state."""

    def __init__(self, inputs: int, hidden: int = 512, layers: int = 2, fc: tuple[int, int, int] = (256, 128, 64),
                 agents: int = 0, core: str = "lstm"):
        super().__init__()
        self.core = core
        self.hidden, self.layers = (hidden, layers) if core == "lstm" else (1, 1)
        self.encoder = nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU())
        self.agent_embedding = nn.Embedding(agents, hidden) if agents else None
        if self.agent_embedding is not None:
            nn.init.zeros_(self.agent_embedding.weight)
        if core == "lstm":
            self.lstm = nn.LSTM(hidden, hidden, layers, batch_first=True)
        else:
            self.mlp = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                     nn.Linear(hidden, hidden), nn.ReLU())
        self.fc = nn.Sequential(nn.Linear(hidden, fc[0]), nn.ReLU(), nn.Linear(fc[0], fc[1]), nn.ReLU(),
                                nn.Linear(fc[1], fc[2]), nn.ReLU(), nn.Linear(fc[2], 1))

    def initial_state(self, batch: int) -> tuple[Tensor, Tensor]:
        z = torch.zeros(batch, self.layers, self.hidden)
        return z, z.clone()

    def trunk(self, x: Tensor, state: tuple[Tensor, Tensor]) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        """x (B, T, inputs) -> the trunk's output (B, T, hidden), the state after the last step."""
        z = self.encoder(x)
        if self.core == "mlp":
            return self.mlp(z), state
        h, c = state
        if z.shape[1] == 1:  # one step: the cells (see lstm_step)
            y, h, c = lstm_step(self.lstm, z[:, 0], h, c)
            return y[:, None], (h, c)
        y, (h, c) = self.lstm(z, (h.transpose(0, 1).contiguous(), c.transpose(0, 1).contiguous()))
        return y, (h.transpose(0, 1), c.transpose(0, 1))

    def head(self, y: Tensor) -> Tensor:
        """The trunk's output (B, T, hidden) -> values (B, T, agents), or (B, T, 1) without agents."""
        y = y[:, :, None]
        if self.agent_embedding is not None:
            y = y + self.agent_embedding.weight
        return self.fc(y)[..., 0]

    def forward(self, x: Tensor, state: tuple[Tensor, Tensor]) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        """x (B, T, inputs) -> values (B, T, agents or 1), the state after the last step."""
        y, state = self.trunk(x, state)
        return self.head(y), state


def export_actor(actor: Actor, path, agent: int = 0) -> torch.jit.ScriptModule:
    """Script the actor's deployment form (agent `agent`'s id baked in, for a shared actor with ids)
    and save it (`torch.jit.load(path)` alone loads it)."""
    module = torch.jit.script(actor.step_form(agent).eval())
    torch.jit.save(module, str(path))
    return module
