"""The actor runtime: actors, topics, services, parameters, clocks, launch, recording."""

from visurf.actors._actor import Actor, ActorState, OverflowPolicy
from visurf.actors._clock import Clock, SimClock, WallClock, wait_with_timeout
from visurf.actors._services import Parameter, Parameters, Services
from visurf.actors._system import ActorSystem, Failure, Strategy, SupervisionPolicy
from visurf.actors._topics import (
    CONTACT_TOPIC,
    DEFORM_TOPIC,
    FORCE_TOPIC,
    POSE_TOPIC,
    WRENCH_TOPIC,
    QoS,
    Subscription,
    Topic,
    TopicBus,
    form_rejected_topic,
    form_state_topic,
)

__all__ = [
    "CONTACT_TOPIC",
    "DEFORM_TOPIC",
    "FORCE_TOPIC",
    "POSE_TOPIC",
    "WRENCH_TOPIC",
    "Actor",
    "ActorState",
    "ActorSystem",
    "Clock",
    "Failure",
    "OverflowPolicy",
    "Parameter",
    "Parameters",
    "QoS",
    "Services",
    "SimClock",
    "Strategy",
    "Subscription",
    "SupervisionPolicy",
    "Topic",
    "TopicBus",
    "WallClock",
    "form_rejected_topic",
    "form_state_topic",
    "wait_with_timeout",
]
