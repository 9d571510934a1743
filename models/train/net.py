"""The paper's attention policy (Section IV-C), in PyTorch.

Inputs are exactly swarm-exec's observation (`crates/rules/src/observe.rs`, FEATURE_VERSION 3), already
normalised there (lengths by the mission's extent, times by its crossing time):
  tasks  [B, M+1, 6]  depot row first: (dx, dy, c, w, c - g, s), s the estimated start if the
                      deciding agent went there now (the greedy heuristic's estimate; not in the paper)
  agents [B, N, 6]    (dx, dy, b, d, e, n)
  mask   [B, M+1]     1 = the node cannot be chosen now (closed, or could deadlock: the fill guard)
Output: logits [B, M+1], 10·tanh-clipped, masked entries exactly MASKED (-1e9).

With `estimated_start=False` (the recipe's ablation switch) the network zeroes the task rows'
sixth feature before embedding it, inside the exported graph too: the observation layout stays
the same everywhere, the network just does not see the estimate.

With `home_only_when_idle` (the default) the network also masks the depot while any task is
selectable: an agent then never goes home while it could still help. Without it, imitation that
is short of perfect sends agents home early and most runs end with tasks left undone (measured
on held-out instances: see models/README.md).

Architecture: linear embeddings of tasks and agents; encoders = agent self-attention, task
self-attention, task→agent cross-attention; decoder = the mean encoded task embedding attends to
the encoded agents (message fusion), then to the cross-encoded tasks (state fusion); a
single-head pointer over the cross-encoded tasks gives the logits. Each attention layer is
multi-head attention + residual + LayerNorm, then a gated-linear-unit feed-forward + residual +
LayerNorm. Attention is written with plain matmul/exp so the ONNX export keeps B, M and N dynamic
(nn.MultiheadAttention's exported graph fixes shapes).
"""
import math

import torch
from torch import nn

TASK_FEATURES = 6
AGENT_FEATURES = 6
ESTIMATED_START = 5  # the task feature the ablation drops (crates/rules/src/observe.rs)
MASKED = -1e9
CLIP = 10.0
SCORE_BOUND = 60.0  # exp(60) · 1000 keys is far below f32's maximum; exp(-60) is far above 0


class MultiHeadAttention(nn.Module):
    def __init__(self, d: int, heads: int):
        super().__init__()
        assert d % heads == 0, "d must be a multiple of heads"
        self.heads, self.dh = heads, d // heads
        self.wq = nn.Linear(d, d, bias=False)
        self.wk = nn.Linear(d, d, bias=False)
        self.wv = nn.Linear(d, d, bias=False)
        self.wo = nn.Linear(d, d, bias=False)

    def split(self, x: torch.Tensor) -> torch.Tensor:
        # [B, L, d] -> [B, heads, L, dh]; -1 keeps L symbolic in the exported graph.
        return x.reshape(x.shape[0], -1, self.heads, self.dh).transpose(1, 2)

    def forward(self, q: torch.Tensor, kv: torch.Tensor) -> torch.Tensor:
        query, key, value = self.split(self.wq(q)), self.split(self.wk(kv)), self.split(self.wv(kv))
        scores = torch.matmul(query, key.transpose(-1, -2)) / math.sqrt(self.dh)
        # softmax(s) V written as (exp(s) V) / Σ exp(s): tract (the default Rust backend) runs a
        # Softmax node row by row in three kernel passes, which on rows of 20-50 keys took 28 %
        # of its time; exp is one element-wise pass and the division moves to the [.., dh] rows.
        # Without softmax's max subtraction exp must stay finite: scores measured on real
        # episodes lie in about [-17.5, 11.3] (models/README.md), so clamping at ±SCORE_BOUND never
        # acts there and only keeps pathological inputs from overflowing.
        weights = torch.exp(torch.clamp(scores, -SCORE_BOUND, SCORE_BOUND))
        attended = torch.matmul(weights, value) / weights.sum(dim=-1, keepdim=True)
        return self.wo(attended.transpose(1, 2).reshape(q.shape[0], -1, self.heads * self.dh))


class GatedFeedForward(nn.Module):
    """GLU feed-forward: W_out (W_a x ⊙ σ(W_b x))."""

    def __init__(self, d: int, hidden: int):
        super().__init__()
        self.value = nn.Linear(d, hidden)
        self.gate = nn.Linear(d, hidden)
        self.out = nn.Linear(hidden, d)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.value(x) * torch.sigmoid(self.gate(x)))


class AttentionLayer(nn.Module):
    def __init__(self, d: int, heads: int, hidden: int):
        super().__init__()
        self.attention = MultiHeadAttention(d, heads)
        self.norm1 = nn.LayerNorm(d)
        self.ff = GatedFeedForward(d, hidden)
        self.norm2 = nn.LayerNorm(d)

    def forward(self, q: torch.Tensor, kv: torch.Tensor) -> torch.Tensor:
        h = self.norm1(q + self.attention(q, kv))
        return self.norm2(h + self.ff(h))


class Policy(nn.Module):
    def __init__(self, d: int = 128, heads: int = 8, hidden: int = 256, home_only_when_idle: bool = True,
                 estimated_start: bool = True):
        super().__init__()
        self.config = {"d": d, "heads": heads, "hidden": hidden, "home_only_when_idle": home_only_when_idle,
                       "estimated_start": estimated_start}
        self.home_only_when_idle = home_only_when_idle
        self.estimated_start = estimated_start
        self.embed_tasks = nn.Linear(TASK_FEATURES, d)
        self.embed_agents = nn.Linear(AGENT_FEATURES, d)
        self.agent_encoder = AttentionLayer(d, heads, hidden)
        self.task_encoder = AttentionLayer(d, heads, hidden)
        self.cross_encoder = AttentionLayer(d, heads, hidden)
        self.message_fusion = AttentionLayer(d, heads, hidden)
        self.state_fusion = AttentionLayer(d, heads, hidden)
        self.pointer_q = nn.Linear(d, d, bias=False)
        self.pointer_k = nn.Linear(d, d, bias=False)
        self.scale = 1.0 / math.sqrt(d)

    def forward(self, tasks: torch.Tensor, agents: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        if self.home_only_when_idle:
            selectable = (1.0 - mask[:, 1:]).sum(dim=1, keepdim=True)
            depot = torch.where(selectable > 0.5, torch.ones_like(mask[:, :1]), mask[:, :1])
            mask = torch.cat([depot, mask[:, 1:]], dim=1)
        if not self.estimated_start:
            # Slices and a zero column, not a weight: the parameters are the same either way.
            tasks = torch.cat([tasks[..., :ESTIMATED_START], torch.zeros_like(tasks[..., ESTIMATED_START:])], dim=-1)
        h_agents = self.embed_agents(agents)
        h_agents = self.agent_encoder(h_agents, h_agents)
        h_tasks = self.embed_tasks(tasks)
        h_tasks = self.task_encoder(h_tasks, h_tasks)
        h_cross = self.cross_encoder(h_tasks, h_agents)
        glimpse = h_tasks.mean(dim=1, keepdim=True)
        glimpse = self.message_fusion(glimpse, h_agents)
        glimpse = self.state_fusion(glimpse, h_cross)
        # [:, 0] rather than squeeze(1): the exporter turns a squeeze of a dynamic axis into an If.
        u = torch.matmul(self.pointer_q(glimpse), self.pointer_k(h_cross).transpose(-1, -2))[:, 0]
        logits = CLIP * torch.tanh(u * self.scale)
        return torch.where(mask > 0.5, torch.full_like(logits, MASKED), logits)
