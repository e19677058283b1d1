"""The contact kernels of one contact law, specialised on its parts at compile time. No I/O.

The chosen parts (:class:`warpdem.contact.compose.PartSet`) are compile-time constants of the
kernels that evaluate contacts: a kernel then holds only the code of the parts it runs, and
needs fewer registers a thread, so that more threads share a GPU multiprocessor.
:func:`contact_kernels` builds the set of one part set once per process, in a Warp module of
its own (``warpdem.contact.kernel_set.<part set key>``), so that the part sets of one
process are compiled (and cached on disk) apart and never stand in for one another. Each
formula is written once: in the parts (warpdem.contact.parts), the composition
(:mod:`.compose`), warpdem.kernels.forces and warpdem.kernels.tool_contacts.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import warp as wp

from ..kernels.forces import define_sphere_kernels
from ..kernels.tool_contacts import define_tool_contact_forces
from .compose import define_contact_apart, define_contact_pair

__all__ = ["ContactKernels", "contact_kernels", "contact_module_name"]


class ContactKernels(NamedTuple):
    """The kernels of one part set that evaluate contacts (see warpdem.kernels.forces and warpdem.kernels.tool_contacts)."""

    contact_forces: wp.Kernel
    pair_forces: wp.Kernel
    slot_forces: wp.Kernel
    gather_slot_forces: wp.Kernel
    tool_contact_forces: wp.Kernel
    tool_group_contact_forces: wp.Kernel

    @property
    def module(self) -> wp.Module:
        """The Warp module that holds them (e.g. for ``wp.compile_aot_module``)."""
        return self.contact_forces.module


def contact_module_name(part_set) -> str:
    """Name of the Warp module of the part set, e.g. ``warpdem.contact.kernel_set.hertz_none_history_none``
    (the part names by kind, warpdem.contact.registry.KINDS)."""
    return f"{__name__}.{part_set.key.replace('.', '_').replace('+', '_')}"


@functools.cache
def contact_kernels(part_set) -> ContactKernels:
    """The contact kernels of the parts ``part_set`` (built on the first call, the same objects after)."""
    module = wp.get_module(contact_module_name(part_set))
    wp.set_module_options({"enable_backward": False}, module=module)
    contact_pair = define_contact_pair(part_set, module)
    sphere = define_sphere_kernels(part_set, contact_pair, module, define_contact_apart(part_set, module))
    return ContactKernels(*sphere, *define_tool_contact_forces(part_set, contact_pair, module))
