"""Configuration samplers as data: uniform, or a Gaussian mixture mixed with uniform (FIRE, STATIC).

With probability `mix` (FIRE's lambda) a centre of the instance's environment is drawn uniformly and
N(0, sigma^2 I) noise is added; otherwise the sample is uniform within the joint limits. Samples are
clamped to the limits. An environment without centres samples uniformly.
"""

import warp as wp

from .fk import RobotArrays

wp.set_module_options({"enable_backward": False})


@wp.struct
class SamplerArrays:
    centers: wp.array2d(dtype=float)  # (K, D): all environments' mixture centres
    center_start: wp.array(dtype=wp.int32)  # environment e owns centres [start[e], start[e+1])
    sigma: float
    mix: float


@wp.func
def uniform01(rng: wp.array(dtype=wp.uint32), b: int) -> float:
    s = rng[b]
    x = wp.randf(s)
    rng[b] = s
    return x


@wp.func
def normal01(rng: wp.array(dtype=wp.uint32), b: int) -> float:
    s = rng[b]
    x = wp.randn(s)
    rng[b] = s
    return x


@wp.func
def clamp_to_limits(robot: RobotArrays, j: int, x: float) -> float:
    return wp.clamp(x, robot.lower[j], robot.upper[j])


@wp.func
def perturb_center(sampler: SamplerArrays, robot: RobotArrays, k: int, rng: wp.array(dtype=wp.uint32), b: int,
                   out: wp.array2d(dtype=float), row: int):
    for j in range(robot.dof):
        out[row, j] = clamp_to_limits(robot, j, sampler.centers[k, j] + sampler.sigma * normal01(rng, b))


@wp.func
def sample_state(
    # Model
    sampler: SamplerArrays,
    robot: RobotArrays,
    # In
    e: int,
    rng: wp.array(dtype=wp.uint32),
    b: int,
    # Out
    out: wp.array2d(dtype=float),
    row: int,
) -> bool:
    """Draw one configuration into out[row]; True when it came from the mixture."""
    k0 = sampler.center_start[e]
    k1 = sampler.center_start[e + 1]
    if k1 > k0 and uniform01(rng, b) < sampler.mix:
        k = wp.min(k0 + int(uniform01(rng, b) * float(k1 - k0)), k1 - 1)
        perturb_center(sampler, robot, k, rng, b, out, row)
        return True
    for j in range(robot.dof):
        out[row, j] = robot.lower[j] + uniform01(rng, b) * (robot.upper[j] - robot.lower[j])
    return False


@wp.func
def sample_near(
    # Model
    sampler: SamplerArrays,
    robot: RobotArrays,
    # In
    e: int,
    rng: wp.array(dtype=wp.uint32),
    b: int,
    work: wp.array2d(dtype=float),
    near_row: int,
    radius: float,
    # Out
    out_row: int,
) -> bool:
    """Local sample around work[near_row] (BiEST's expansion).

    With probability `mix`, a mixture centre within `radius` of the node is perturbed (seed paper
    Sec. IV-E); without such a centre, or otherwise, uniform in the box of half-width `radius`
    around the node (OMPL's sampleUniformNear), clamped to the limits.
    """
    k0 = sampler.center_start[e]
    k1 = sampler.center_start[e + 1]
    if k1 > k0 and uniform01(rng, b) < sampler.mix:
        chosen = int(-1)
        seen = int(0)
        for k in range(k0, k1):
            d = float(0.0)
            for j in range(robot.dof):
                x = sampler.centers[k, j] - work[near_row, j]
                d += x * x
            if d <= radius * radius:
                seen += 1
                if uniform01(rng, b) * float(seen) < 1.0:  # reservoir sampling: uniform over the seen
                    chosen = k
        if chosen >= 0:
            perturb_center(sampler, robot, chosen, rng, b, work, out_row)
            return True
    for j in range(robot.dof):
        x = work[near_row, j] + radius * (2.0 * uniform01(rng, b) - 1.0)
        work[out_row, j] = clamp_to_limits(robot, j, x)
    return False
