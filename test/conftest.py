"""Shared fixtures: paths, the JMA Kobe record from ../shared, an rclpy context."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
KOBE_NS = ROOT.parent / 'shared' / 'data' / 'records' / 'kobe_jma_1995' / 'RSN1106_KOBE_KJM000.AT2'


@pytest.fixture(scope='session')
def kobe_ns() -> Path:
    """Path of the JMA Kobe NS record; skips when ../shared/data is absent (it is never copied here)."""
    if not KOBE_NS.is_file():
        pytest.skip(f'JMA Kobe record not found at {KOBE_NS} (../shared/data/records is not on this machine)')
    return KOBE_NS


@pytest.fixture
def rclpy_context():
    """An initialised rclpy context for one test, shut down afterwards."""
    rclpy = pytest.importorskip('rclpy')
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    yield context
    rclpy.shutdown(context=context)
