"""A Mitsuba 3 BSDF plugin with radcast's mixed material model, for the cross-check only.

radcast's material (src/material/mod.rs) is `diffuse/pi + specular * GGX(F = 1) +
transmission * dielectric(ior)` with the opaque lobes two-sided and the dielectric's front
outside. Mitsuba cannot build this from its own plugins when a dielectric lobe is present
(`twosided` refuses transmissive BSDFs, so the opaque lobes would be black from inside), and
its `blendbsdf` reports the sampled lobe's pdf rather than the mixture's, which biases MIS
when a lobe is smooth. This plugin (`type="radcast_mixed"`) composes Mitsuba's own lobes
(`diffuse`, `conductor`/`roughconductor` with material "none", `dielectric`/
`roughdielectric`) and does the mixing itself:

- lobe k is chosen with probability p_k (its weight, as in to_mitsuba.py's blend) and holds
  its reflectance divided by p_k, so that sum_k p_k f_k is radcast's BSDF;
- opaque lobes are evaluated and sampled in a frame flipped to the side of `wi` (what
  Mitsuba's `twosided` does), the dielectric as it is;
- a sample from a smooth (delta) lobe carries that lobe's weight and the discrete pdf
  p_k * pdf_k; any other sample carries the whole non-delta mixture's value and pdf, which
  is what the integrator's MIS with emitter sampling (through `eval`/`pdf`) assumes.

Parameters are strings of three numbers (`diffuse`, `specular`, `transmission`) and floats
(`alpha`, `ior`). `register()` must run after `mitsuba.set_variant`.
"""

import drjit as dr
import mitsuba as mi

SMOOTH_ALPHA = 1e-3


def _rgb(props, name):
    return [float(x) for x in props[name].split()] if props.has_property(name) else [0.0, 0.0, 0.0]


def _lobes(d, s, t, alpha, ior):
    """[(p, plugin dict, two_sided)] with sum p = 1 and sum p * f = radcast's BSDF."""
    ws, wt = max(s), max(t)
    parts = []
    if max(d) > 0:
        parts.append((1.0 - ws - wt, d, lambda c: {"type": "diffuse", "reflectance": {"type": "rgb", "value": c}}, True))
    if ws > 0:
        def cond(c):
            if alpha < SMOOTH_ALPHA:
                return {"type": "conductor", "material": "none", "specular_reflectance": {"type": "rgb", "value": c}}
            return {"type": "roughconductor", "material": "none", "distribution": "ggx", "alpha": alpha,
                    "specular_reflectance": {"type": "rgb", "value": c}}
        parts.append((ws, s, cond, True))
    if wt > 0:
        def diel(c):
            base = {"int_ior": ior, "ext_ior": 1.0, "specular_reflectance": {"type": "rgb", "value": c},
                    "specular_transmittance": {"type": "rgb", "value": c}}
            if alpha < SMOOTH_ALPHA:
                return dict(base, type="dielectric")
            return dict(base, type="roughdielectric", distribution="ggx", alpha=alpha)
        parts.append((wt, t, diel, False))
    total = sum(p[0] for p in parts)
    out = []
    for w, c, make, two in parts:
        if w <= 0:
            raise ValueError("radcast_mixed: a lobe without weight")
        scaled = [x * total / w for x in c]
        if max(scaled) > 1 + 1e-6:
            raise ValueError("radcast_mixed: a lobe would need reflectance > 1")
        out.append((w / total, make([min(x, 1.0) for x in scaled]), two))
    return out


class RadcastMixed(mi.BSDF):
    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        alpha = props["alpha"] if props.has_property("alpha") else 0.0
        ior = props["ior"] if props.has_property("ior") else 1.5
        spec = _lobes(_rgb(props, "diffuse"), _rgb(props, "specular"), _rgb(props, "transmission"), alpha, ior)
        self.lobes = [(p, mi.load_dict(d), two) for p, d, two in spec]
        flags = mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
        for _, b, _ in self.lobes:
            flags = flags | b.flags()
        self.m_flags = flags
        self.m_components = [b.flags() for _, b, _ in self.lobes]

    @staticmethod
    def _flip(v, back):
        return mi.Vector3f(v.x, v.y, dr.select(back, -v.z, v.z))

    def sample(self, ctx, si, sample1, sample2, active=True):
        wi0 = mi.Vector3f(si.wi)
        back = mi.Frame3f.cos_theta(wi0) < 0
        bs = dr.zeros(mi.BSDFSample3f)
        weight = dr.zeros(mi.Color3f)
        chosen_p = dr.zeros(mi.Float)
        lo = 0.0
        n = len(self.lobes)
        for k, (p, b, two) in enumerate(self.lobes):
            m = active & (sample1 >= lo)
            if k < n - 1:
                m &= sample1 < lo + p
            u = dr.clip((sample1 - lo) / p, 0.0, 0.99999994)
            if two:
                si.wi = self._flip(wi0, back)
            bk, wk = b.sample(ctx, si, u, sample2, m)
            si.wi = wi0
            wo = self._flip(bk.wo, back) if two else bk.wo
            bs.wo = dr.select(m, wo, bs.wo)
            bs.pdf = dr.select(m, bk.pdf, bs.pdf)
            bs.eta = dr.select(m, bk.eta, bs.eta)
            bs.sampled_type = dr.select(m, bk.sampled_type, bs.sampled_type)
            bs.sampled_component = dr.select(m, mi.UInt32(k), bs.sampled_component)
            weight = dr.select(m, wk, weight)
            chosen_p = dr.select(m, p, chosen_p)
            lo += p
        delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
        ok = active & (bs.pdf > 0)
        smooth = ok & delta
        rough = ok & ~delta
        value = self.eval(ctx, si, bs.wo, rough)
        pdf = self.pdf(ctx, si, bs.wo, rough)
        weight = dr.select(rough, dr.select(pdf > 0, value / pdf, 0.0), weight)
        bs.pdf = dr.select(rough, pdf, dr.select(smooth, chosen_p * bs.pdf, 0.0))
        weight = dr.select(ok, weight, 0.0)
        return bs, weight

    def eval(self, ctx, si, wo, active=True):
        wi0 = mi.Vector3f(si.wi)
        back = mi.Frame3f.cos_theta(wi0) < 0
        value = dr.zeros(mi.Color3f)
        for p, b, two in self.lobes:
            if two:
                si.wi = self._flip(wi0, back)
                v = b.eval(ctx, si, self._flip(wo, back), active)
                si.wi = wi0
            else:
                v = b.eval(ctx, si, wo, active)
            value += p * v
        return dr.select(active, value, 0.0)

    def pdf(self, ctx, si, wo, active=True):
        wi0 = mi.Vector3f(si.wi)
        back = mi.Frame3f.cos_theta(wi0) < 0
        pdf = dr.zeros(mi.Float)
        for p, b, two in self.lobes:
            if two:
                si.wi = self._flip(wi0, back)
                q = b.pdf(ctx, si, self._flip(wo, back), active)
                si.wi = wi0
            else:
                q = b.pdf(ctx, si, wo, active)
            pdf += p * q
        return dr.select(active, pdf, 0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

    def to_string(self):
        return f"RadcastMixed[{len(self.lobes)} lobes]"


def register():
    mi.register_bsdf("radcast_mixed", lambda props: RadcastMixed(props))
